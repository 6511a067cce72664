"""
The identification node over real DDS against the real emulator process (lockstep).

The fit follows the figures the emulator runs with, limits are enforced before anything moves,
Ctrl-C finalises and SIGKILL keeps every completed chunk, step mode publishes the reference ahead
of its stamp and records the closed-loop topics.
"""
import time

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory

from ros_harness import NodeProcess

from dob_control.identification.pipeline import IdentifyOptions, identify
from dob_control.recording.reader import read_experiment, read_messages

SMALL = dict(poses=['1'], axes=[True, False, False], repetitions=1, period_samples=500,
             f_min_hz=1.0, f_max_hz=50.0, n_periods=2, settle_s=0.2)


def _run_identification(tmp_path, emulator_params, ident_params, timeout=120.0):
    NodeProcess('robot_emulator', params=dict(lockstep=True, **emulator_params))
    ident = NodeProcess('identification', params=dict(output_dir=str(tmp_path), **ident_params))
    try:
        code = ident.proc.wait(timeout)
    except Exception:  # noqa: BLE001
        pytest.fail('identification did not finish:\n' + ident.log()[-2000:])
    return code, ident


def _fit_errors(paths, truth):
    res = identify(paths, IdentifyOptions())
    fit = res.main_fit()
    return {k: fit[k] / v - 1 for k, v in truth.items()}, res


@pytest.mark.parametrize('figures', [
    {},                                                     # the docs/reference.md §1 figures
    dict(m1=120.0, b1=300.0, m2=15.0, b2=500.0, k_spring=3.0e5, delay_s=0.0045),
], ids=['spec-figures', 'other-figures'])
def test_linear_fit_recovers_the_emulator_figures_within_2_percent(tmp_path, figures):
    code, ident = _run_identification(tmp_path, dict(preset='linear', **figures), SMALL)
    assert code == 0, ident.log()[-3000:]
    paths = sorted(tmp_path.glob('*.mcap'))
    assert [p.name for p in paths] == ['ident_pose1_x_rep1.mcap']
    truth = dict(delay_s=figures.get('delay_s', 0.003), M1=figures.get('m1', 88.889),
                 B1=figures.get('b1', 222.42), M2=figures.get('m2', 22.231),
                 B2=figures.get('b2', 722.47), k=figures.get('k_spring', 2.2231e5))
    err, res = _fit_errors(paths, truth)
    assert max(abs(e) for e in err.values()) < 0.02, err
    meta = read_experiment(paths[0])
    assert meta['experiment'] == 'multisine' and meta['pose'] == 'pose1'
    assert meta['emulator_parameters']['preset'] == 'linear'
    assert 'experiment 1 of 1' in ident.log()


def test_excitation_over_the_speed_limit_is_refused_before_moving(tmp_path, probe):
    from geometry_msgs.msg import PoseStamped
    commands = []
    probe.node.create_subscription(PoseStamped, '/robot/pose_command', commands.append, 10)
    NodeProcess('robot_emulator', params=dict(lockstep=True, preset='linear', max_speed=0.05))
    probe.wait_for_node('/robot_emulator')
    ident = NodeProcess('identification', params=dict(
        output_dir=str(tmp_path), **dict(SMALL, amplitude=0.2)))
    code = ident.proc.wait(60)
    for _ in range(20):
        probe.spin_once(0.05)
    log = ident.log()
    assert code == 2, log
    assert 'refused' in log and 'max_speed' in log
    assert commands == [] and not list(tmp_path.glob('*.mcap'))


def _wait_for_file(path, min_bytes, proc, timeout=60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.stat().st_size > min_bytes:
            return
        assert proc.alive(), proc.log()[-2000:]
        time.sleep(0.05)
    pytest.fail(f'{path} did not grow past {min_bytes} bytes')


LONG = dict(SMALL, n_periods=20, repetitions=1)


def test_ctrl_c_finalises_the_recording(tmp_path):
    NodeProcess('robot_emulator', params=dict(lockstep=True, preset='linear'))
    ident = NodeProcess('identification', params=dict(output_dir=str(tmp_path), **LONG))
    path = tmp_path / 'ident_pose1_x_rep1.mcap'
    _wait_for_file(path, 200_000, ident)
    code = ident.stop()
    assert code == 130, ident.log()[-2000:]
    assert 'finalised' in ident.log_path.read_text()
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()         # a footer and a summary: finalised
    assert summary is not None and summary.statistics.message_count > 1000


def test_sigkill_leaves_every_completed_chunk_readable(tmp_path):
    NodeProcess('robot_emulator', params=dict(lockstep=True, preset='linear'))
    ident = NodeProcess('identification', params=dict(output_dir=str(tmp_path), **LONG))
    path = tmp_path / 'ident_pose1_x_rep1.mcap'
    _wait_for_file(path, 400_000, ident)
    ident.kill()
    size = path.stat().st_size
    decoded, chunks = 0, 0
    with open(path, 'rb') as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        try:
            for item in reader.iter_decoded_messages(log_time_order=False):
                assert item.decoded_message is not None
                decoded += 1
        except EndOfFile:
            pass
    # the same count from the chunk records themselves: every complete chunk's messages
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk
    expected = 0
    with open(path, 'rb') as f:
        try:
            for rec in StreamReader(f, emit_chunks=True).records:
                if isinstance(rec, Chunk):
                    chunks += 1
                    expected += sum(isinstance(r, Message) for r in breakup_chunk(rec))
        except EndOfFile:
            pass
    assert chunks >= 2 and size > 400_000
    assert decoded == expected > 1000
    assert len(list(read_messages(path))) == expected


def _fake_controller(probe, **params):
    import rclpy
    node = rclpy.create_node('dob_controller', context=probe.context)
    for name, value in params.items():
        node.declare_parameter(name, value)
    probe.executor.add_node(node)
    return node


def test_step_mode_refuses_a_controller_reference_timeout_shorter_than_the_run(tmp_path,
                                                                               probe):
    node = _fake_controller(probe, nominal_model='proposed', reference_timeout_s=0.5)
    ident = NodeProcess('identification', params=dict(
        experiment='step', output_dir=str(tmp_path), emulator_node="''", duration_s=3.0,
        step_time_s=1.0))
    deadline = time.monotonic() + 90
    while ident.alive() and time.monotonic() < deadline:
        probe.spin_once(0.01)
    log = ident.log()
    assert ident.proc.wait(10) == 2, log
    assert 'reference_timeout_s 0.5 s' in log and '-p reference_timeout_s:=0.0' in log
    assert not list(tmp_path.iterdir())
    probe.executor.remove_node(node)
    node.destroy_node()


def test_step_mode_publishes_the_reference_ahead_and_records(tmp_path, probe):
    """
    The probe plays the controller.

    It is /dob_controller (with parameters to record; reference_timeout_s off, as a lockstep step
    run needs), answers every emulator step with a hold command, and collects the references. The
    recording ends on the run's last stamp on every per-step topic, however late the recorder's
    subscriptions deliver.
    """
    from geometry_msgs.msg import PoseStamped, TwistStamped
    node = _fake_controller(probe, nominal_model='proposed', tau_n=0.0265,
                            reference_timeout_s=0.0)
    refs = []
    node.create_subscription(TwistStamped, '/dob_controller/reference_velocity',
                             refs.append, 10)
    pub = node.create_publisher(PoseStamped, '/robot/pose_command', 10)
    last = [-1]

    def answer(msg):
        st = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        if st > last[0] and refs:          # start the robot once the reference is there
            last[0] = st
            pub.publish(msg)
    node.create_subscription(PoseStamped, '/robot/pose', answer, 10)
    NodeProcess('robot_emulator', params=dict(lockstep=True, preset='linear'))
    ident = NodeProcess('identification', params=dict(
        experiment='step', output_dir=str(tmp_path), file_prefix='step_test',
        step_velocity=0.05, step_time_s=0.5, duration_s=1.0))
    deadline = time.monotonic() + 90
    while ident.alive() and time.monotonic() < deadline:
        probe.spin_once(0.01)
    assert ident.proc.wait(10) == 0, ident.log()[-3000:]
    stamps = [(r.header.stamp.sec + r.header.stamp.nanosec * 1e-9, r.twist.linear.x)
              for r in refs]
    assert stamps[0] == (0.0, 0.0)
    assert (0.5, 0.05) in stamps
    path = tmp_path / 'step_test.mcap'
    meta = read_experiment(path)
    assert meta['experiment'] == 'step' and meta['step_velocity'] == 0.05
    assert meta['controller_parameters']['nominal_model'] == 'proposed'
    topics = {m.topic for m in read_messages(path)}
    assert {'/robot/pose', '/robot/velocity', '/robot/pose_command',
            '/dob_controller/reference_velocity'} <= topics
    last_pose = max(m.log_time_ns for m in read_messages(path, ['/robot/pose']))
    assert last_pose > 1.0e9
    per_step = ('/robot/pose', '/robot/velocity', '/robot/joint_states', '/robot/pose_command')
    last = {t: max(m.log_time_ns for m in read_messages(path, [t])) for t in per_step}
    assert len(set(last.values())) == 1, last       # every topic up to the same last stamp
    stamps = sorted({m.log_time_ns for m in read_messages(path, ['/robot/velocity'])})
    assert all(b - a == 2_000_000 for a, b in zip(stamps, stamps[1:])), 'a gap'
    assert 'run ends at' in ident.log()
    probe.executor.remove_node(node)
    node.destroy_node()


# A bad start-up parameter (repetitions 0, an unknown experiment or pose) ends the node with
# one line and exit 2 before it waits for anything: its wording is test/unit/test_refusals.py's
# (the functions the node runs), the exit status and the line end to end
# test/integration/test_bad_input.py's.


def test_step_mode_without_a_controller_ends_after_wait_timeout_s(tmp_path):
    """
    A lockstep robot that nobody answers repeats its resting stamp: the run ends (exit 1).

    Before, the node waited for ever (a newcomer's controller that never joined the domain).
    """
    code, ident = _run_identification(tmp_path, dict(preset='linear'), dict(
        experiment='step', wait_timeout_s=3.0, duration_s=3.0, step_time_s=1.0))
    log = ident.log()
    assert code == 1, log[-2000:]
    assert 'repeated its stamp 0.000 s for more than wait_timeout_s 3 s' in log
    assert 'check dob_controller' in log
    # what arrived is kept: the recording is finalised and readable
    (path,) = tmp_path.glob('*.mcap')
    assert read_experiment(path)['experiment'] == 'step'
