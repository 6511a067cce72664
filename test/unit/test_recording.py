"""
MCAP recording library.

Independent readers decode everything; a killed recorder keeps every completed chunk; Ctrl-C-style
close finalises; metadata round-trips.
"""
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory

from dob_control.recording.definitions import message_definition

from dob_control.recording.reader import ReadState, read_experiment, read_messages, topic_types

from dob_control.recording.writer import Recorder


def _sample_messages():
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    out = []
    for k in range(300):
        stamp = Time(sec=k // 500, nanosec=(k % 500) * 2_000_000)
        p = PoseStamped()
        p.header.stamp, p.header.frame_id = stamp, 'base_link'
        p.pose.position.x, p.pose.position.y, p.pose.orientation.w = 0.8 + 1e-5 * k, -0.1, 1.0
        t = TwistStamped()
        t.header.stamp = stamp
        t.twist.linear.x = 0.001 * k
        v = Vector3Stamped()
        v.header.stamp, v.vector.z = stamp, -k * 0.5
        j = JointState(name=[f'joint_{i}' for i in range(1, 7)],
                       position=[0.1 * i + k for i in range(6)], velocity=[0.0] * 6)
        j.header.stamp = stamp
        c = Clock(clock=stamp)
        log_ns = k * 2_000_000
        out += [('/robot/pose', log_ns, p), ('/robot/velocity', log_ns, t),
                ('/dob_controller/disturbance', log_ns, v), ('/robot/joint_states', log_ns, j),
                ('/clock', log_ns, c)]
        if k % 100 == 0:
            d = DiagnosticArray(status=[DiagnosticStatus(
                level=DiagnosticStatus.WARN, name='robot_emulator: loop', message=f'k={k}',
                values=[KeyValue(key='period_us', value='2000')])])
            d.header.stamp = stamp
            out.append(('/diagnostics', log_ns, d))
            out.append(('/notes', log_ns, String(data=f'note {k}')))
    return out


def _fields(msg):
    """Return a comparable nested view of a rclpy or mcap_ros2 dynamic message."""
    if isinstance(msg, (int, float, str, bytes)):
        return msg
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == 'array':
        return [_fields(m) for m in msg]
    if hasattr(msg, 'get_fields_and_field_types'):
        names = list(msg.get_fields_and_field_types())
    else:
        names = list(msg.__slots__)
    return {n: _fields(getattr(msg, n)) for n in names}


def _normalise(view):
    if isinstance(view, dict):
        return {k: _normalise(v) for k, v in view.items()}
    if isinstance(view, list):
        return [_normalise(v) for v in view]
    if isinstance(view, bytes) and len(view) == 1:  # byte fields: rclpy b'\x01', mcap int
        return view[0]
    return float(view) if isinstance(view, float) else view


def test_every_message_decodes_with_mcap_ros2_support(tmp_path):
    path = tmp_path / 'all_types.mcap'
    msgs = _sample_messages()
    with Recorder(path, chunk_size=8 * 1024, metadata={'experiment': 'test', 'kp': 2000.0,
                                                       'poses': ['pose1', 'pose2']}) as rec:
        for topic, t, m in msgs:
            rec.write(topic, m, t)
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(msgs)
        assert summary.statistics.chunk_count > 3
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
        assert {ci.compression for ci in summary.chunk_indexes} <= {'zstd', 'lz4'}
        decoded = list(reader.iter_decoded_messages(log_time_order=False))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert len(decoded) == len(msgs)
    ours = list(read_messages(path))
    assert len(ours) == len(msgs)
    for (topic, t, m), d, o in zip(msgs, decoded, ours):
        assert d.channel.topic == topic == o.topic and d.message.log_time == t == o.log_time_ns
        assert type(o.message) is type(m) and o.message == m
        assert _normalise(_fields(d.decoded_message)) == _normalise(_fields(m))
    assert meta['experiment']['kp'] == '2000.0'
    assert read_experiment(path) == {'experiment': 'test', 'kp': 2000.0,
                                     'poses': ['pose1', 'pose2']}
    assert topic_types(path)['/robot/pose'] == 'geometry_msgs/msg/PoseStamped'


def test_schema_is_the_full_concatenated_definition():
    text = message_definition('geometry_msgs/msg/PoseStamped')
    for dep in ('std_msgs/Header', 'builtin_interfaces/Time', 'geometry_msgs/Pose',
                'geometry_msgs/Point', 'geometry_msgs/Quaternion'):
        assert f'\nMSG: {dep}\n' in text
    assert text.count('=' * 80) == 5


RECORDER_SCRIPT = textwrap.dedent("""
    import sys, time
    from geometry_msgs.msg import TwistStamped
    from dob_control.recording.writer import Recorder
    rec = Recorder(sys.argv[1], chunk_size=16 * 1024, flush_interval_s=0.2,
                   metadata={'experiment': 'kill-test'})
    on_disk = 0
    k = 0
    while True:
        m = TwistStamped()
        m.header.stamp.sec, m.header.stamp.nanosec = k // 500, (k % 500) * 2000000
        m.twist.linear.x = float(k)
        rec.write('/robot/velocity', m, k * 2000000)
        k += 1
        if rec.messages_on_disk != on_disk:
            on_disk = rec.messages_on_disk
            print('on_disk', on_disk, flush=True)
        if k % 200 == 0:
            time.sleep(0.01)
""")


def _start_recorder(path):
    return subprocess.Popen([sys.executable, '-c', RECORDER_SCRIPT, str(path)],
                            stdout=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for_chunks(proc, n_lines):
    on_disk = 0
    for _ in range(n_lines):
        line = proc.stdout.readline()
        assert line.startswith('on_disk'), line
        on_disk = int(line.split()[1])
    return on_disk


def test_sigkilled_recorder_leaves_every_completed_chunk_readable(tmp_path):
    path = tmp_path / 'killed.mcap'
    proc = _start_recorder(path)
    try:
        on_disk = _wait_for_chunks(proc, 6)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        # anything printed after our last read was also on disk before the kill
        on_disk = max([on_disk] + [int(ln.split()[1]) for ln in proc.stdout if
                                   ln.startswith('on_disk')])
    finally:
        if proc.poll() is None:
            proc.kill()
    assert on_disk > 0
    # an independent, streaming reader decodes every message of every completed chunk
    values = []
    with open(path, 'rb') as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        try:
            for item in reader.iter_decoded_messages(log_time_order=False):
                values.append(item.decoded_message.twist.linear.x)
        except EndOfFile:
            pass
    assert len(values) >= on_disk
    assert values == [float(k) for k in range(len(values))]  # in order, nothing missing
    state = ReadState()
    state_msgs = list(read_messages(path, state=state))  # and ours reads the same prefix
    assert len(state_msgs) == len(values)
    assert state.truncated  # it really was killed before finalising
    assert read_experiment(path) == {'experiment': 'kill-test'}


def test_closed_recorder_refuses_writes(tmp_path):
    from std_msgs.msg import String
    rec = Recorder(tmp_path / 'x.mcap')
    rec.close()
    rec.close()
    with pytest.raises(RuntimeError, match='closed'):
        rec.write('/s', String(), 0)


def test_stamp_drain_waits_for_every_topic_to_reach_the_end():
    from dob_control.experiments.stamp_drain import StampDrain
    d = StampDrain(1_000, ['/a', '/b'], {'/a': 400})
    assert d.missing() == ['/a', '/b'] and not d.complete
    d.note('/b', 1_200)                 # later than the end counts
    d.note('/a', 900)
    d.note('/c', 5_000)                 # not expected: ignored
    assert d.missing() == ['/a']
    assert d.describe_missing() == '/a (last 0.000 s)'
    d.note('/a', 1_000)
    assert d.complete and StampDrain(5, []).complete


def test_output_dir_problem(tmp_path):
    from dob_control.recording.output_dir import output_dir_problem
    (tmp_path / 'f').write_text('x')
    assert output_dir_problem(tmp_path / 'new' / 'deeper') is None
    assert output_dir_problem(tmp_path) is None
    assert 'not a directory' in output_dir_problem(tmp_path / 'f')
    assert 'cannot be created' in output_dir_problem(tmp_path / 'f' / 'sub')
    assert 'empty' in output_dir_problem('')
    assert not (tmp_path / 'new').exists()


@pytest.mark.skipif(not os.path.isdir('/proc/self'), reason='needs Linux /proc')
def test_output_dir_problem_asks_the_file_system_not_the_permission_bits(tmp_path):
    """/proc passes os.access for root but takes no directory: the mkdir itself is the probe."""
    from dob_control.recording.output_dir import output_dir_problem
    for path in ('/proc/dob_control_nope', '/proc/dob_control_nope/deeper'):
        why = output_dir_problem(path)
        assert why is not None and 'cannot be created' in why and path in why, why
    assert 'cannot be created' in output_dir_problem(tmp_path / ('a' * 300))
    before = sorted(tmp_path.iterdir())
    assert output_dir_problem(tmp_path / 'a' / 'b' / 'c') is None
    assert output_dir_problem(tmp_path) is None
    assert sorted(tmp_path.iterdir()) == before      # the probe left nothing behind


def _probe_siblings(args):
    root, i, rounds = args
    from dob_control.recording.output_dir import output_dir_problem
    return [output_dir_problem(Path(root) / f'run{k}' / f'part{k % 3}' / f'node{i}')
            for k in range(rounds)]


def test_output_dir_probes_of_sibling_folders_side_by_side_never_refuse(tmp_path):
    """Nodes given run<k>/ms and run<k>/st at once: parents made and removed by the others."""
    import multiprocessing
    # forked, not spawned: four processes racing on one file system, no new interpreters
    with multiprocessing.get_context('fork').Pool(4) as pool:
        results = pool.map(_probe_siblings, [(str(tmp_path), i, 400) for i in range(4)])
    problems = sorted({r for rs in results for r in rs if r is not None})
    assert problems == []
    # no file is left; a parent one probe made while another used it may stay, empty
    assert [f for f in tmp_path.rglob('*') if not f.is_dir()] == []
