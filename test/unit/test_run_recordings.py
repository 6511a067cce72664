"""
The identification run's recording bookkeeping (`experiments.run_recordings`), without DDS.

Most tests inject `FakeRecorder` (it keeps what is written in a list instead of writing MCAP),
so that where each message went can be compared with the rule of the module docstring written
out by hand; the messages are CDR byte strings built here with `struct` (header stamp after the
4-byte encapsulation). One test records into a real `dob_control.recording.Recorder` in
tmp_path and reads the file back with mcap's own reader.
"""
import struct

from mcap.reader import make_reader

from dob_control.experiments.run_recordings import (Closed, RunComplete, RunRecordings,
                                                    stamp_from_cdr, TimedOut, TYPES)

MS = 1_000_000
RATE = 500.0              # Hz: the robot's stamps are 2 ms apart
WAIT = 2.5                # wait_timeout_s


class FakeRecorder:
    """Stands in for `Recorder`: keeps (topic, type, data, stamp) and counts like it."""

    def __init__(self, path, metadata=None):
        self.path = path
        self.metadata = metadata
        self.written = []
        self.closed = False

    def write_serialized(self, topic, msg_type, data, log_time_ns=None):
        assert not self.closed, 'written after close'
        self.written.append((topic, msg_type, data, log_time_ns))

    @property
    def message_count(self):
        return len(self.written)

    @property
    def bytes_written(self):
        return 1_500_000

    def close(self):
        self.closed = True

    def stamps(self, topic=None):
        return [st for t, _, _, st in self.written if topic is None or t == topic]


def cdr(stamp_ns: int, payload: bytes = b'') -> bytes:
    """Return a little-endian CDR message whose first field is the header stamp `stamp_ns`."""
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    return b'\x00\x01\x00\x00' + struct.pack('<iI', sec, nsec) + payload


def make(**kw) -> RunRecordings:
    return RunRecordings(RATE, WAIT, recorder_class=FakeRecorder, **kw)


def test_the_stamp_is_read_from_the_cdr_header_in_either_byte_order():
    assert stamp_from_cdr(cdr(3 * 10**9 + 250)) == 3 * 10**9 + 250
    big = b'\x00\x00\x00\x00' + struct.pack('>iI', 7, 9)
    assert stamp_from_cdr(big) == 7 * 10**9 + 9
    assert stamp_from_cdr(b'\x00\x01\x00') == 0


def test_messages_before_a_recording_opens_wait_and_only_those_in_its_window_are_written():
    r = make()
    for st in (0, 2 * MS, 4 * MS, 6 * MS):
        assert r.record_raw('/robot/velocity', cdr(st), now=0.0) == []
    r.start('a.mcap', {'k': 1}, start_ns=4 * MS)
    assert r.recorder.metadata == {'k': 1}
    assert r.recorder.stamps() == [4 * MS, 6 * MS]
    assert r.recorder.written[0][1] == TYPES['/robot/velocity']
    r.record_raw('/robot/velocity', cdr(8 * MS), now=0.0)       # inside: written at once
    assert r.recorder.stamps() == [4 * MS, 6 * MS, 8 * MS]
    r.start('b.mcap', {}, start_ns=0)                           # the kept ones were used up
    assert r.recorder.stamps() == []


def test_a_stamp_after_the_windows_end_is_kept_not_written():
    r = make()
    r.start('a.mcap', {}, start_ns=-1)
    r.window_end_ns = 10 * MS
    r.record_raw('/robot/pose', cdr(10 * MS), now=0.0)
    r.record_raw('/robot/pose', cdr(12 * MS), now=0.0)
    assert r.recorder.stamps() == [10 * MS]
    r.start('b.mcap', {}, start_ns=12 * MS)                     # the next one takes it
    assert r.recorder.stamps() == [12 * MS]


def test_stamp_zero_repeats_are_written_at_stamp_zero_and_are_no_gap():
    r = make()
    r.start('a.mcap', {}, start_ns=-1)                          # a step run: from every stamp
    rec = r.recorder
    for st in (0, 0, 0, 2 * MS):
        r.record_raw('/robot/pose', cdr(st), now=0.0)
    assert rec.stamps() == [0, 0, 0, 2 * MS]
    assert r.finish(2 * MS, ['/robot/pose'], [], now=0.0) == [Closed(rec, {})]
    later = make()
    later.start('b.mcap', {}, start_ns=2 * MS)                  # a later window: not taken
    later.record_raw('/robot/pose', cdr(0), now=0.0)
    assert later.recorder.stamps() == []


def test_a_finishing_and_an_open_recording_at_once_each_take_their_window():
    r = make()
    r.start('a.mcap', {}, start_ns=0)
    first = r.recorder
    r.record_raw('/robot/pose', cdr(10 * MS), now=0.0)
    r.record_raw('/robot/velocity', cdr(8 * MS), now=0.0)
    assert r.finish(10 * MS, ['/robot/pose', '/robot/velocity'], [], now=0.0) == []
    r.start('b.mcap', {}, start_ns=12 * MS)
    second = r.recorder
    r.record_raw('/robot/pose', cdr(12 * MS), now=0.0)          # the open one's
    r.record_raw('/robot/velocity', cdr(10 * MS), now=0.0)      # the finishing one's: closes
    assert first.stamps('/robot/velocity') == [8 * MS, 10 * MS]
    assert first.stamps('/robot/pose') == [10 * MS]
    assert second.stamps() == [12 * MS]
    assert first.closed and not second.closed
    assert r.finishing == []


def test_diagnostics_go_at_their_own_stamp_into_the_open_else_the_last_finishing_one():
    r = make()
    r.record_raw('/diagnostics', cdr(5 * MS), now=0.0, latest_ns=9 * MS)   # nothing open
    r.start('a.mcap', {}, start_ns=100 * MS)
    assert r.recorder.stamps() == []                            # not kept for later either
    r.record_raw('/diagnostics', cdr(5 * MS), now=0.0, latest_ns=9 * MS)   # before the window
    r.record_raw('/diagnostics', cdr(0), now=0.0, latest_ns=9 * MS)        # no stamp: newest
    assert r.recorder.stamps() == [5 * MS, 9 * MS]
    first = r.recorder
    r.record_raw('/robot/pose', cdr(100 * MS), now=0.0)
    r.finish(100 * MS, ['/robot/pose', '/robot/velocity', '/diagnostics'],
             ['/robot/velocity', '/diagnostics'], now=0.0)
    r.record_raw('/diagnostics', cdr(200 * MS), now=0.0)       # no open one: the finishing one
    assert first.stamps('/diagnostics')[-1] == 200 * MS
    assert r.finishing[0][1].topics == ('/robot/pose', '/robot/velocity')   # not waited for
    r.start('b.mcap', {}, start_ns=300 * MS)
    r.record_raw('/diagnostics', cdr(150 * MS), now=0.0)       # the open one, whatever stamp
    assert r.recorder.stamps() == [150 * MS]


def test_a_recording_closes_when_every_published_topic_reached_its_end_then_the_run_completes():
    r = make()
    r.start('a.mcap', {}, start_ns=0)
    rec = r.recorder
    r.record_raw('/robot/pose', cdr(20 * MS), now=0.0)
    r.end_of_run()
    # /robot/velocity has a publisher but delivered nothing yet; joint_states is not published
    out = r.finish(20 * MS, ['/robot/pose', '/robot/velocity', '/robot/joint_states'],
                   ['/robot/velocity'], now=0.0)
    assert out == [] and not rec.closed
    assert r.finishing[0][1].missing() == ['/robot/velocity']
    assert r.record_raw('/robot/velocity', cdr(18 * MS), now=1.0) == []
    out = r.record_raw('/robot/velocity', cdr(20 * MS), now=1.0)   # the end stamp: done
    assert out == [Closed(rec, {}), RunComplete()]
    assert rec.closed and rec.stamps('/robot/velocity') == [18 * MS, 20 * MS]


def test_the_drain_waits_for_every_published_per_step_topic_but_not_diagnostics():
    """The step run's end (moved here from the step protocol, which built the same drain)."""
    r = make()
    r.start('a.mcap', {}, start_ns=-1)
    r.record_raw('/robot/pose', cdr(20 * MS), now=0.0)
    r.record_raw('/robot/velocity', cdr(18 * MS), now=0.0)
    assert r.finish(20 * MS, ['/robot/pose', '/robot/velocity', '/diagnostics'],
                    ['/diagnostics'], now=0.0) == []
    drain = r.finishing[0][1]
    assert drain.topics == ('/robot/pose', '/robot/velocity')
    assert drain.describe_missing() == '/robot/velocity (last 0.018 s)'


def test_a_recording_past_its_wall_deadline_is_finalised_and_names_the_lagging_topics():
    r = make()
    r.start('out/a.mcap', {}, start_ns=0)
    rec = r.recorder
    r.record_raw('/robot/pose', cdr(1500 * MS), now=10.0)
    r.record_raw('/robot/velocity', cdr(560 * MS), now=10.0)
    r.end_of_run()
    assert r.finish(1500 * MS, ['/robot/pose', '/robot/velocity', '/robot/joint_states'],
                    ['/robot/joint_states'], now=10.0) == []
    assert r.close_drained(10.0 + WAIT) == []                  # at the deadline: not yet
    out = r.close_drained(10.0 + WAIT + 0.1)
    assert out == [TimedOut(rec, (
        'out/a.mcap finalised without the end of the run: /robot/velocity (last 0.560 s), '
        '/robot/joint_states (nothing) did not reach 1.500 s within wait_timeout_s 2.5 s'))]
    assert rec.closed


def test_skipped_robot_samples_and_lost_controller_outputs_are_counted_per_recording():
    r = make()
    r.start('a.mcap', {}, start_ns=0)
    rec = r.recorder
    # /robot/pose 0, 2, 8, 8 (repeat), 6 (older), 10 ms: 2 samples missing (4 and 6 ms)
    for st in (0, 2, 8, 8, 6, 10):
        r.record_raw('/robot/pose', cdr(st * MS), now=0.0)
    # five pose commands, three controller outputs on one topic, none on the other
    for st in (0, 2, 4, 6, 8):
        r.record_raw('/robot/pose_command', cdr(st * MS), now=0.0)
    for st in (0, 4, 8):
        r.record_raw('/dob_controller/command_velocity', cdr(st * MS), now=0.0)
    # a controller output is no robot output: its 4 ms steps are no gap
    out = r.finish(10 * MS, ['/robot/pose'], [], now=0.0)
    assert out == [Closed(rec, {'/robot/pose': 2, '/dob_controller/command_velocity': 2})]
    assert out[0].summary() == 'recorded a.mcap (14 messages, 1.50 MB)'
    assert out[0].gap_warning() == ('a.mcap: stamps skipped inside the run '
                                    '(/dob_controller/command_velocity 2, /robot/pose 2)')
    # the counts start afresh for the next recording
    r.start('b.mcap', {}, start_ns=12 * MS)
    nxt = r.recorder
    for st in (12, 14):
        r.record_raw('/robot/pose', cdr(st * MS), now=0.0)
    out = r.finish(14 * MS, ['/robot/pose'], [], now=0.0)
    assert out == [Closed(nxt, {})] and out[0].gap_warning() is None


def test_own_messages_go_into_the_open_recording_only_and_close_all_finalises_everything():
    r = make()
    r.record_own('/identification/events', 'std_msgs/msg/String', b'x', 0)    # nothing open
    r.start('a.mcap', {}, start_ns=0)
    first = r.recorder
    r.record_own('/identification/events', 'std_msgs/msg/String', b'x', 4 * MS)
    assert first.written == [('/identification/events', 'std_msgs/msg/String', b'x', 4 * MS)]
    r.finish(10 * MS, ['/robot/pose'], ['/robot/pose'], now=0.0)
    r.start('b.mcap', {}, start_ns=12 * MS)
    second = r.recorder
    assert r.close_all() == [first, second]
    assert first.closed and second.closed and r.recorder is None and r.finishing == []


def test_a_real_recorder_holds_what_the_rules_route_into_it(tmp_path):
    from dob_control.recording.writer import Recorder
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message

    def pose(st):
        msg = PoseStamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(st, 1_000_000_000)
        msg.pose.position.x = st * 1e-9
        return serialize_message(msg)

    r = RunRecordings(RATE, WAIT, recorder_class=Recorder)
    r.record_raw('/robot/pose', pose(0), now=0.0)              # before the window: dropped
    r.record_raw('/robot/pose', pose(2 * MS), now=0.0)
    r.start(tmp_path / 'a.mcap', {'experiment': 'step'}, start_ns=2 * MS)
    r.record_raw('/robot/pose', pose(4 * MS), now=0.0)
    r.end_of_run()
    out = r.finish(4 * MS, ['/robot/pose'], [], now=0.0)
    assert [type(o) for o in out] == [Closed, RunComplete]
    with open(tmp_path / 'a.mcap', 'rb') as f:
        reader = make_reader(f)
        got = [(ch.topic, sc.name, m.log_time, m.data)
               for sc, ch, m in reader.iter_messages()]
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    assert got == [('/robot/pose', 'geometry_msgs/msg/PoseStamped', st, pose(st))
                   for st in (2 * MS, 4 * MS)]
    assert meta == {'experiment': {'experiment': 'step'}}


def test_nothing_is_written_to_a_closed_recording():
    r = make()
    r.start('a.mcap', {}, start_ns=0)
    r.record_raw('/robot/pose', cdr(4 * MS), now=0.0)
    rec = r.recorder
    r.finish(4 * MS, ['/robot/pose'], [], now=0.0)
    assert rec.closed
    r.record_raw('/robot/pose', cdr(4 * MS), now=0.0)          # a late repeat: kept, not written
    assert rec.stamps() == [4 * MS]


def test_each_recording_closes_with_the_robots_lockstep_holds_while_it_was_open(tmp_path):
    from dob_control.experiments.run_recordings import LOCKSTEP_METADATA, lockstep_timeouts
    from dob_control.recording.writer import Recorder
    r = RunRecordings(RATE, WAIT, recorder_class=Recorder)
    r.start(tmp_path / 'none.mcap', {'experiment': 'step'}, start_ns=0)
    r.close_all()                                      # the robot never reported a count
    assert lockstep_timeouts(tmp_path / 'none.mcap') is None
    r.robot_lockstep_timeouts(2)                       # two holds before this recording
    r.start(tmp_path / 'a.mcap', {'experiment': 'step'}, start_ns=0)
    r.record_raw('/robot/pose', cdr(2 * MS), now=0.0)
    r.robot_lockstep_timeouts(3)
    r.finish(2 * MS, ['/robot/pose'], [], now=0.0)     # closes complete
    r.start(tmp_path / 'b.mcap', {'experiment': 'step'}, start_ns=4 * MS)
    r.close_all()                                      # interrupted: closed all the same
    assert lockstep_timeouts(tmp_path / 'a.mcap') == 1
    assert lockstep_timeouts(tmp_path / 'b.mcap') == 0
    with open(tmp_path / 'a.mcap', 'rb') as f:
        meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    assert meta[LOCKSTEP_METADATA] == {'lockstep_timeouts': '1',
                                       'robot_lockstep_timeouts': '3'}


def test_a_recording_finalised_at_its_deadline_is_not_closed_again_by_close_all(tmp_path):
    """The failed run's `close` (close_all) after a `TimedOut`: the file is closed once."""
    from dob_control.experiments.run_recordings import lockstep_timeouts
    from dob_control.recording.writer import Recorder
    r = RunRecordings(RATE, WAIT, recorder_class=Recorder)
    r.robot_lockstep_timeouts(0)
    r.start(tmp_path / 'a.mcap', {'experiment': 'step'}, start_ns=0)
    r.record_raw('/robot/pose', cdr(2 * MS), now=0.0)
    r.end_of_run()
    assert r.finish(4 * MS, ['/robot/pose'], [], now=0.0) == []
    out = r.close_drained(now=WAIT + 1.0)
    assert [type(o) for o in out] == [TimedOut]
    assert r.close_all() == [out[0].recorder]          # met again: no second close
    assert lockstep_timeouts(tmp_path / 'a.mcap') == 0
