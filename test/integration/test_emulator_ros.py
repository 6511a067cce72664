"""
Robot_emulator over real DDS: the installed executable, a test node in lockstep with it.

Every run starts the executable through the ament index (ros_harness.NodeProcess) and talks
to it over the session's private domain. No assertion on wall-clock time: time-outs only
bound the waits.
"""
import math
import time
from pathlib import Path

import numpy as np
from ament_index_python.packages import get_package_share_directory
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from robot_emulator.loop_status import RECENT_REJECTION_S
from ros_harness import NodeProcess, executable_path
from dob_control.ros.hot_path import HotPath
from excitation import multisine

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
CONFIG = Path(__file__).resolve().parents[2] / 'config'
T = 0.002


def ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class LockstepClient:
    """
    Answers each new step of the emulator with one pose command.

    It waits on the nodes' own hot-path wait set (`HotPath`, used here without its thread),
    so the probe's executor never steals the outputs.
    """

    def __init__(self, probe):
        self.probe = probe
        node = probe.node
        self.pub = node.create_publisher(PoseStamped, '/robot/pose_command', QOS)
        self.hot = HotPath(node, 'lockstep client')
        for kind, msg_type, topic in (('pose', PoseStamped, '/robot/pose'),
                                      ('vel', TwistStamped, '/robot/velocity'),
                                      ('js', JointState, '/robot/joint_states')):
            self.hot.subscription(msg_type, topic, QOS, self._keep(kind))
        self.pending = {}  # stamp -> {kind: msg}
        self.last = -1
        self.cmd = PoseStamped()

    def connect(self, timeout=30.0):
        self.probe.wait_for_subscriber(self.pub, timeout)
        self.probe.wait_for_publisher('/robot/pose', timeout)

    def next_step(self, timeout=10.0):
        """Return (stamp_ns, pose, vel, js) of the next stamp after the last one returned."""
        deadline = time.monotonic() + timeout
        while True:
            done = sorted(s for s, d in self.pending.items() if len(d) == 3 and s > self.last)
            if done:
                s = done[0]
                d = self.pending.pop(s)
                for old in [k for k in self.pending if k <= s]:
                    del self.pending[old]
                self.last = s
                return s, d['pose'], d['vel'], d['js']
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError('no new emulator step')
            self.hot.take_ready(self.hot.wait(min(left, 0.1)))

    def _keep(self, kind):
        def keep(m, _info):
            self.pending.setdefault(ns(m.header.stamp), {})[kind] = m
        return keep

    def send(self, stamp_ns, p, quat=(0.0, 0.7071067811865476, 0.0, 0.7071067811865476),
             frame='base_link'):
        c = self.cmd
        c.header.frame_id = frame
        c.header.stamp.sec, c.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
        c.pose.position.x, c.pose.position.y, c.pose.position.z = (float(v) for v in p)
        (c.pose.orientation.x, c.pose.orientation.y, c.pose.orientation.z,
         c.pose.orientation.w) = (float(v) for v in quat)
        self.pub.publish(c)


def pos(m):
    p = m.pose.position
    return np.array([p.x, p.y, p.z])


def quat(m):
    q = m.pose.orientation
    return (q.x, q.y, q.z, q.w)


def vel(m):
    v = m.twist.linear
    return np.array([v.x, v.y, v.z])


def run_lockstep(client, vi, timeout=10.0):
    """
    Drive the emulator with command velocities vi (n, 3).

    P_k = p_{k-1} + vi_k T, p_{-1} the resting reported pose; returns per-step stamps, velocities,
    positions, joints.
    """
    s, pose, v, js = client.next_step(30.0)
    p = pos(pose)
    q = quat(pose)
    stamps, vs, ps, jss = [s], [vel(v)], [pos(pose)], [list(js.position)]
    for k in range(len(vi)):
        p = p + vi[k] * T
        client.send(s, p, q)
        s, pose, v, js = client.next_step(timeout)
        stamps.append(s)
        vs.append(vel(v))
        ps.append(pos(pose))
        jss.append(list(js.position) + list(js.velocity))
    return np.array(stamps), np.array(vs), np.array(ps), jss


def start(params, probe, **kw):
    proc = NodeProcess('robot_emulator', params=params, **kw)
    probe.wait_for_node('/robot_emulator')
    return proc


# ---------------------------------------------------------------------------------------
def test_ament_index_resolves_the_executable():
    exe = executable_path('robot_emulator')  # prefix/lib/dob_control/robot_emulator
    assert exe.name == 'robot_emulator' and exe.parent.name == 'dob_control'
    assert 'from dob_control.ros.launcher import robot_emulator' in exe.resolve().read_text()
    from dob_control.ros.launcher import NODE_MODULES
    assert NODE_MODULES['robot_emulator'] == 'robot_emulator.node'
    share = Path(get_package_share_directory('dob_control'))
    assert (share / 'config' / 'poses.yaml').exists()
    assert (share / 'config' / 'emulator_lockstep_linear.yaml').exists()


def test_lockstep_over_dds_is_the_step_core_sample_for_sample(probe, node_log_dir):
    """
    Multisine on x, linear preset, pose 1: the node's outputs are the ROS-free core's.

    The velocities reported over DDS, with Vi_k answering the stamp t_k (the documented
    convention), equal bit for bit those of `robot_emulator.emulator.Emulator` stepped
    in-process with the same commands; the core's response is the exact sampled Td R and its
    six poses' spread (test/unit/test_emulator_core.py, ``stepped``). One sample off, or a
    command lost or applied twice, and they differ.
    """
    from robot_emulator.emulator import Config, Emulator
    proc = start({'lockstep': True, 'preset': 'linear'}, probe)
    client = LockstepClient(probe)
    client.connect()
    N, periods = 1000, 3
    lines = np.arange(1, 81)  # 0.5 .. 40 Hz
    vi = np.zeros((N * periods, 3))
    vi[:, 0] = np.tile(multisine(N, lines, 0.01), periods)
    stamps, vs, _, _ = run_lockstep(client, vi)
    assert np.all(np.diff(stamps) == 2_000_000)
    assert proc.alive()
    emu = Emulator(Config.from_preset('linear', lockstep=True))
    p = emu.outputs().position.copy()
    core = [emu.outputs().velocity.copy()]
    for v in vi:
        p = p + v * emu.T
        core.append(emu.advance(p).velocity.copy())
    np.testing.assert_array_equal(vs, np.array(core))
    assert np.std(vs[:, 0]) > 0 and np.all(vs[:, 1:] == 0.0)


def test_two_lockstep_runs_are_identical(probe, node_log_dir):
    k = np.arange(400)
    vi = np.stack([0.02 * np.sin(2 * np.pi * 3 * k * T), 0.01 * np.cos(2 * np.pi * 7 * k * T),
                   0.005 * np.sin(2 * np.pi * 11 * k * T)], axis=1)
    runs = []
    for _ in range(2):
        proc = start({'lockstep': True, 'preset': 'realistic', 'seed': 7}, probe)
        client = LockstepClient(probe)
        client.connect()
        stamps, vs, ps, jss = run_lockstep(client, vi)
        proc.stop()
        runs.append((stamps, vs, ps, np.array(jss[1:])))
        probe.node.destroy_publisher(client.pub)
        for s in client.hot.subscriptions:
            probe.node.destroy_subscription(s)
    for a, b in zip(*runs):
        assert np.array_equal(a, b)
    assert np.std(runs[0][1][:, 0]) > 0  # it did move (and noise is on)


class Diagnostics:

    def __init__(self, probe):
        self.probe = probe
        self.msgs = []
        probe.node.create_subscription(DiagnosticArray, '/diagnostics', self.msgs.append, QOS)

    def latest(self):
        st = self.msgs[-1].status[0]
        return st, {kv.key: kv.value for kv in st.values}

    def wait_for(self, pred, timeout=10.0, what='diagnostics'):
        def ok():
            return self.msgs and pred(*self.latest())
        self.probe.spin_until(ok, timeout, what)
        return self.latest()


def test_every_bad_input_is_refused_and_the_node_stays_up(probe, node_log_dir):
    proc = start({'lockstep': True, 'preset': 'linear', 'lockstep_timeout_s': 0.3,
                  'joint_limit_margin_rad': 0.255, 'max_speed': 5.0}, probe)
    diag = Diagnostics(probe)
    client = LockstepClient(probe)
    client.connect()
    s, pose, _, _ = client.next_step(30)
    p, q = pos(pose), quat(pose)
    good = 0

    def answer(p_cmd, **kw):
        nonlocal s
        client.send(kw.pop('stamp', s), p_cmd, **kw)
        s2, pose2, v2, _ = client.next_step(10)
        assert s2 == s + 2_000_000  # the step advanced (holding on a bad sample)
        s = s2
        return pos(pose2), vel(v2)

    for _ in range(5):
        p = p + [2e-5, 0, 0]
        answer(p, quat=q)
        good += 1
    bad = [
        ('frame', dict(p_cmd=p, quat=q, frame='world')),
        ('nonfinite', dict(p_cmd=[math.nan, p[1], p[2]], quat=q)),
        ('nonfinite', dict(p_cmd=[math.inf, p[1], p[2]], quat=q)),
        ('quaternion', dict(p_cmd=p, quat=(0.0, 0.0, 0.0, 0.9))),
        ('speed', dict(p_cmd=p + [0.02, 0, 0], quat=q)),  # 10 m/s
        ('workspace', dict(p_cmd=[2.0, 0.0, 1.0], quat=q)),
        ('joint_limits', dict(p_cmd=p + [-4e-3, 0, 0], quat=q)),
    ]
    for code, kw in bad:
        answer(**kw)
        assert proc.alive()
    # stale: answers an older step -> not taken; the proper answer then advances the step
    client.send(s - 2_000_000, p, q)
    p = p + [2e-5, 0, 0]
    answer(p, quat=q)
    # out of order: a future stamp is accepted, then an earlier one is refused
    p = p + [2e-5, 0, 0]
    answer(p, quat=q, stamp=s + 10_000_000_000)
    client.send(s, p, q)   # stamp before the accepted future one: not an answer
    answer(p, quat=q, stamp=0)  # unstamped: accepted
    # lockstep timeout: say nothing, the emulator advances on its own
    s2, _, _, _ = client.next_step(10)
    assert s2 == s + 2_000_000
    s = s2
    codes = ('frame', 'nonfinite', 'quaternion', 'speed', 'workspace', 'joint_limits',
             'stale', 'out_of_order', 'lockstep_timeout')
    st, kv = diag.wait_for(lambda st, kv: all(f'count_{c}' in kv for c in codes), 10,
                           'every rejection counted on /diagnostics')
    assert kv['count_nonfinite'] == '2'
    assert st.level == DiagnosticStatus.WARN  # rejected commands, no fault latched
    assert kv['fault'] == 'none'
    assert proc.alive()
    log = proc.log()
    for c in codes:
        assert f'[{c}]' in log, c
    # and it still follows good commands
    p = p + [2e-5, 0, 0]
    answer(p, quat=q)
    assert proc.alive()


def test_fault_state_holds_until_reset(probe, node_log_dir):
    proc = start({'lockstep': True, 'preset': 'linear', 'fault_reaction': 'fault'}, probe)
    diag = Diagnostics(probe)
    client = LockstepClient(probe)
    client.connect()
    s, pose, _, _ = client.next_step(30)
    p, q = pos(pose), quat(pose)
    client.send(s, [math.nan, 0, 0], q)
    s, pose, _, _ = client.next_step(10)
    x_fault = pos(pose)
    for _ in range(100):  # commands move +x at 0.01 m/s; the robot must hold
        p = p + [2e-5, 0, 0]
        client.send(s, p, q)
        s, pose, v, _ = client.next_step(10)
    assert np.array_equal(pos(pose), x_fault) and np.all(vel(v) == 0)
    st, kv = diag.wait_for(lambda st, kv: st.level == DiagnosticStatus.ERROR, 10,
                           'ERROR on /diagnostics')
    assert 'nonfinite' in kv['fault']
    cli = probe.node.create_client(Trigger, '/robot_emulator/reset')
    assert cli.wait_for_service(timeout_sec=10)
    fut = cli.call_async(Trigger.Request())
    probe.spin_until(fut.done, 10, 'reset response')
    assert fut.result().success and 'nonfinite' in fut.result().message
    p = pos(pose)
    for _ in range(100):
        p = p + [2e-5, 0, 0]
        client.send(s, p, q)
        s, pose, v, _ = client.next_step(10)
    assert pos(pose)[0] - x_fault[0] > 1e-3  # it moves again
    diag.wait_for(lambda st, kv: kv['fault'] == 'none', 10, 'fault cleared')
    assert proc.alive()


def _set(probe, name, value, kind):
    cli = probe.node.create_client(SetParameters, '/robot_emulator/set_parameters')
    assert cli.wait_for_service(timeout_sec=10)
    pv = ParameterValue(type=kind)
    field = {ParameterType.PARAMETER_DOUBLE: 'double_value',
             ParameterType.PARAMETER_INTEGER: 'integer_value',
             ParameterType.PARAMETER_STRING: 'string_value',
             ParameterType.PARAMETER_DOUBLE_ARRAY: 'double_array_value'}[kind]
    setattr(pv, field, value)
    fut = cli.call_async(SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
    probe.spin_until(fut.done, 10, f'set {name}')
    return fut.result().results[0]


def test_params_file_and_run_time_parameters(probe, node_log_dir):
    params_file = CONFIG / 'emulator_lockstep_linear.yaml'
    proc = NodeProcess('robot_emulator', ros_args=['--params-file', str(params_file)])
    probe.wait_for_node('/robot_emulator')
    probe.wait_for_publisher('/clock')  # lockstep: from the file
    cli = probe.node.create_client(GetParameters, '/robot_emulator/get_parameters')
    assert cli.wait_for_service(timeout_sec=10)
    fut = cli.call_async(GetParameters.Request(names=['preset', 'lockstep', 'pose', 'kp']))
    probe.spin_until(fut.done, 10, 'get_parameters')
    vals = fut.result().values
    assert vals[0].string_value == 'linear' and vals[1].bool_value is True
    assert vals[2].string_value == 'nominal' and vals[3].double_value == 2000.0
    D, S, A = (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_STRING,
               ParameterType.PARAMETER_DOUBLE_ARRAY)
    r = _set(probe, 'kp', 1500.0, D)
    assert r.successful, r.reason
    r = _set(probe, 'kp', -1.0, D)
    assert not r.successful and '-1' in r.reason
    r = _set(probe, 'rate_hz', 1000.0, D)
    assert not r.successful and 'read-only' in r.reason
    r = _set(probe, 'fault_reaction', 'explode', S)
    assert not r.successful and 'explode' in r.reason and 'reject' in r.reason
    r = _set(probe, 'workspace_min', [0.1, 0.2], A)
    assert not r.successful and '3 values' in r.reason
    r = _set(probe, 'workspace_min', [2.0, 0.0, 0.0], A)
    assert not r.successful and 'below workspace_max' in r.reason
    r = _set(probe, 'cogging_nm', [1.0] * 6, A)
    assert r.successful, r.reason
    # the Nyquist rate of the 500 Hz interface bounds the frequencies live too (issue 19)
    r = _set(probe, 'velocity_filter_hz', 1000.0, D)
    assert not r.successful and r.reason == (
        'refused: velocity_filter_hz = 1000 Hz: must be below the Nyquist rate 250 Hz of the '
        '500 Hz interface (allowed 0.1 <= velocity_filter_hz < 250 Hz); nothing changed')
    r = _set(probe, 'velocity_filter_hz', 249.0, D)
    assert r.successful, r.reason
    # each accepted set is one log line naming what changed, old -> new (an atomic set of
    # two: one line; set_parameters sets each of its parameters as a set of its own)
    cli = probe.node.create_client(SetParametersAtomically,
                                   '/robot_emulator/set_parameters_atomically')
    assert cli.wait_for_service(timeout_sec=10)
    two = [Parameter(name='ki', value=ParameterValue(type=D, double_value=30000.0)),
           Parameter(name='max_speed', value=ParameterValue(type=D, double_value=0.5))]
    fut = cli.call_async(SetParametersAtomically.Request(parameters=two))
    probe.spin_until(fut.done, 10, 'set ki and max_speed')
    assert fut.result().result.successful, fut.result().result.reason
    lines = ['parameters changed (kp: 2000 -> 1500)',
             'parameters changed (cogging_nm: [1.2, 1.2, 0.8, 0.12, 0.12, 0.05] -> '
             '[1, 1, 1, 1, 1, 1])',
             'parameters changed (velocity_filter_hz: 150 -> 249)',
             'parameters changed (ki: 40000 -> 30000, max_speed: 1 -> 0.5)']
    probe.spin_until(lambda: lines[-1] in proc.log(), 10, 'the parameter lines in the log')
    log = proc.log()
    assert [ln for ln in lines if ln in log] == lines
    assert log.count('parameters changed') == len(lines)       # none for the refused sets
    assert proc.alive()


def test_real_time_mode_publishes_and_the_watchdog_holds(probe, node_log_dir):
    proc = start({'command_timeout_s': 0.1}, probe)
    diag = Diagnostics(probe)
    poses = []
    probe.node.create_subscription(PoseStamped, '/robot/pose', poses.append, QOS)
    pub = probe.node.create_publisher(PoseStamped, '/robot/pose_command', QOS)
    probe.wait_for_subscriber(pub)
    probe.spin_until(lambda: len(poses) > 50, 10, 'real-time outputs')
    stamps = np.array([ns(m.header.stamp) for m in poses])
    assert np.all(np.diff(stamps) > 0)  # strictly increasing
    p = pos(poses[-1])
    for _ in range(20):
        m = PoseStamped()
        m.header.frame_id = 'base_link'
        m.header.stamp = poses[-1].header.stamp
        m.pose = poses[-1].pose
        m.pose.position.x = p[0]
        pub.publish(m)
        probe.spin_once(0.002)
    st, kv = diag.wait_for(lambda st, kv: kv.get('count_watchdog', '0') != '0', 10,
                           'watchdog on /diagnostics')
    assert 'period_lateness_us_p99' in kv and kv['mode'] == 'real time'
    assert proc.alive()


def _ramp(client, s, p, q, step, n):
    """Send n commands p + step, p + 2 step, ...; return the last stamp, command and pose."""
    for _ in range(n):
        p = p + step
        client.send(s, p, q)
        s, pose, _, js = client.next_step(10)
    return s, p, pose, js


def _reset(probe):
    cli = probe.node.create_client(Trigger, '/robot_emulator/reset')
    assert cli.wait_for_service(timeout_sec=10)
    fut = cli.call_async(Trigger.Request())
    probe.spin_until(fut.done, 10, 'reset response')
    return fut.result()


def test_stop_at_the_singularity_and_back_out_over_dds(probe, node_log_dir):
    """
    min_sigma 0.25 (pose 1 has 0.263) puts the limit 4 cm along +x.

    A ramp into it is stopped with a 'singularity' line on /diagnostics and in the log; a reversed
    ramp from the reported pose is accepted at once and the robot comes back: with fault_reaction
    reject, and with fault after ~/reset. /diagnostics then says what is true now (issue 19):
    with reject, WARN up to RECENT_REJECTION_S of robot time after the last refused command and
    OK from the next step on; with fault, OK from the step of the reset on. Steps are judged by
    their stamps (the client pauses at a step and waits for its status; no wall-clock bound).
    """
    window_steps = round(RECENT_REJECTION_S / T)
    for reaction in ('reject', 'fault'):
        # lockstep_timeout_s 60: the pauses below must not be taken for a silent client
        proc = start({'lockstep': True, 'preset': 'linear', 'min_sigma': 0.25,
                      'fault_reaction': reaction, 'lockstep_timeout_s': 60.0}, probe)
        diag = Diagnostics(probe)
        client = LockstepClient(probe)
        client.connect()
        s, pose, _, _ = client.next_step(30)
        p0, q = pos(pose), quat(pose)
        s, p, pose, _ = _ramp(client, s, p0, q, np.array([1e-4, 0, 0]), 600)  # 6 cm at 0.05 m/s
        x_stop = pos(pose)[0]
        assert 0.03 < x_stop - p0[0] < 0.05
        if reaction == 'fault':
            st, kv = diag.wait_for(lambda st, kv: st.level == DiagnosticStatus.ERROR, 10,
                                   'fault on /diagnostics')
            assert 'singularity' in kv['fault'] and 'min_sigma 0.25' in kv['fault']
            assert _reset(probe).success
            step = s // 2_000_000                  # the client waits at this step
            st, kv = diag.wait_for(lambda st, kv: kv['fault'] == 'none', 10, 'reset status')
            assert (int(kv['step']), st.level, st.message) == (step, DiagnosticStatus.OK,
                                                               'running')
            assert kv['last_rejection_sim_time_s'] == 'none' and kv['count_fault'] != '0'
            after_reset = len(diag.msgs)
        else:
            st, kv = diag.wait_for(lambda st, kv: 'count_singularity' in kv, 10,
                                   'singularity on /diagnostics')
            # the ramp goes on past the stop, so by the time a status is sampled the last
            # refusal may already be a 'speed' jump from the held command: the singularity's
            # own line is judged in the log, its count on /diagnostics
            assert 'singularity' in st.message and int(kv['count_singularity']) > 0
        line = next((ln for ln in proc.log().splitlines() if '[singularity]' in ln), '')
        assert 'min_sigma 0.25' in line and 'allowed' in line, proc.log()[-2000:]
        # hold on the reported pose, then reverse from it: every command accepted
        p = pos(pose)
        s, p, pose, _ = _ramp(client, s, p, q, np.zeros(3), 20)
        st, kv = diag.wait_for(lambda st, kv: int(kv['step']) * 2_000_000 >= s, 10, 'diag')
        before = {k: v for k, v in kv.items() if k.startswith('count_')}
        s, p, pose, _ = _ramp(client, s, p, q, np.array([-1e-4, 0, 0]), 300)
        assert x_stop - pos(pose)[0] > 0.025         # it came back (3 cm commanded)
        st, kv = diag.wait_for(lambda st, kv: int(kv['step']) * 2_000_000 >= s, 10, 'diag')
        assert {k: v for k, v in kv.items() if k.startswith('count_')} == before
        assert kv['fault'] == 'none' and kv['held_at_limit'] == 'none'
        if reaction == 'fault':      # nothing refused since the reset: OK at every step
            seen = [m.status[0] for m in diag.msgs[after_reset:]]
            assert seen and all(m.level == DiagnosticStatus.OK for m in seen)
        else:                        # WARN to the end of the window, OK from the next step
            last_ns = round(float(kv['last_rejection_sim_time_s']) * 1e9)
            end = last_ns // 2_000_000 + window_steps
            assert s // 2_000_000 < end        # the back-out took less than the window
            s, p, pose, _ = _ramp(client, s, p, q, np.zeros(3), end - s // 2_000_000)
            st, kv = diag.wait_for(lambda st, kv: int(kv['step']) == end, 10, 'window end')
            assert st.level == DiagnosticStatus.WARN
            # the ramp went on past the stop: its last commands were refused as jumps
            assert 'rejected commands, the last 2.00 s ago (speed: jump' in st.message
            s, p, pose, _ = _ramp(client, s, p, q, np.zeros(3), 1)
            st, kv = diag.wait_for(lambda st, kv: int(kv['step']) == end + 1, 10, 'after it')
            assert (st.level, st.message) == (DiagnosticStatus.OK, 'running')
            assert {k: v for k, v in kv.items() if k.startswith('count_')} == before
        assert proc.alive()
        proc.stop()
        probe.node.destroy_publisher(client.pub)
        for sub in client.hot.subscriptions:
            probe.node.destroy_subscription(sub)


def test_linear_model_is_reported_not_settable(probe, node_log_dir):
    """
    linear_model_x/y/z are the emulator's two-mass figures at its start pose, set by itself.

    At run time they are read-only (a start with a value of its own ends with one line:
    test/unit/test_refusals.py). The figures are those of the ROS-free core with the same
    parameters.
    """
    from robot_emulator.emulator import Config, Emulator
    proc = start({'lockstep': True, 'pose': 3}, probe)
    cli = probe.node.create_client(GetParameters, '/robot_emulator/get_parameters')
    assert cli.wait_for_service(timeout_sec=10)
    names = ['linear_model_x', 'linear_model_y', 'linear_model_z']
    fut = cli.call_async(GetParameters.Request(names=names))
    probe.spin_until(fut.done, 10, 'get_parameters')
    got = [list(v.double_array_value) for v in fut.result().values]
    fig = Emulator(Config(lockstep=True, pose='3')).linear_axis_figures()
    assert got == [[fig[a][k] for k in ('M1', 'B1', 'M2', 'B2', 'k')] for a in 'xyz']
    r = _set(probe, 'linear_model_x', got[0], ParameterType.PARAMETER_DOUBLE_ARRAY)
    assert not r.successful and 'read-only' in r.reason
    assert proc.alive()
