"""
`/identification`: multisine identification and step experiments, recorded to MCAP.

A thin rclpy shell: the protocol is `dob_control.experiment_plan`, the excitation
`dob_control.multisine`, the files `dob_control.recording`.

``experiment:=multisine`` (default)
    Commands the robot on ``/robot/pose_command``. For each pose of ``poses`` (numbers or names
    of config/poses.yaml), moves there smoothly (minimum-jerk, ``move_speed``), then for each
    axis and repetition settles ``settle_s`` and plays the Schroeder multisine as the desired
    position (faded-in transient period, ``n_periods`` measured periods, faded-out period).
    Every measurement step (a distinct stamp of ``/robot/pose``) is answered with exactly one
    command stamped with that step's stamp, so the same code runs the emulator in lockstep or
    in real time, and a real robot. One MCAP file per (pose, axis, repetition):
    ``<output_dir>/<file_prefix>_pose<N>_<axis>_rep<R>.mcap``. Before anything moves the plan
    is checked against the speed limit and workspace box (read from the emulator's parameters
    when ``emulator_node`` answers, else this node's ``max_speed``/``workspace_*``); a plan
    that does not fit is refused with the reason and exit status 2.

    The emulator's ``pose`` is fixed at its start (read-only), and with ``preset:=linear`` its
    dynamics do not follow the TCP; so on the emulator each pose is a run of its own (start
    the emulator with ``pose:=N`` and this node with ``poses:=[N]``; scripts/record_bags.sh
    does this). With a real robot, one run moves through all poses.

``experiment:=step``
    Does not command the robot. Publishes the reference velocity on
    ``/dob_controller/reference_velocity``: zero stamped 0 ("now") once, and a step of
    ``step_velocity`` m/s along ``step_direction`` stamped ``step_time_s`` (simulated time),
    sent in advance and repeated until it is due, since the controller applies the newest
    reference whose stamp is not after the measurement's. Records the robot's and the controller's
    topics and ``/diagnostics``, with the controller's and emulator's parameters in the
    ``experiment`` metadata, into ``<output_dir>/<file_prefix>.mcap``, and exits 0 once a
    measurement stamped after ``duration_s`` arrives and every recorded topic has caught up
    with it. Start it before the controller (in lockstep, simulated time starts when the
    controller answers the first step). The references are sent ahead and not repeated, so a
    controller whose ``reference_timeout_s`` is on and shorter than the run is refused (exit
    2): start it with ``-p reference_timeout_s:=0.0``.

End of a recording: it ends on the run's last stamp, not on a wall-clock grace. The node's
subscriptions deliver each topic in order but not in step with each other (on a busy machine
one lags the others), so after the last step a recording stays open until every recorded
per-step topic (``/diagnostics`` excepted) has delivered that stamp; later stamps are not
written. If one has not within ``wait_timeout_s`` (wall), the file is finalised with what
arrived and the node exits 1 naming the topics and the last stamp each reached.

Every parameter is checked before the node waits for any robot or controller: a bad value is
one line and exit status 2 at once.

Time is the emulator's stamps (simulated time in lockstep). Step times count from 0 when the
first stamp seen is earlier than ``step_time_s`` (lockstep), else from the first stamp
(real-time mode on the wall clock). Every recorded message's log time is its header stamp.

Exit status: 0 done; 1 failure (no measurements within ``wait_timeout_s``, or none for that
long once the run started; a recorded topic that does not reach the run's end; robot
faults); 2 refused plan or bad parameters; 130 interrupted by SIGINT (Ctrl-C), 143 by
SIGTERM, at any moment (start-up, waiting for the robot, mid-run): the open recordings are
finalised (see `dob_control.nodes.entry`).
"""
from __future__ import annotations

import json
import struct
import sys
import time
from collections import deque
from pathlib import Path

from dob_control.nodes import entry
from dob_control.nodes.entry import run_node

TOPICS_ROBOT = ('/robot/pose', '/robot/velocity', '/robot/joint_states', '/diagnostics')
TOPICS_STEP = ('/robot/pose_command', '/robot/pose', '/robot/velocity', '/robot/joint_states',
               '/dob_controller/command_velocity', '/dob_controller/disturbance',
               '/diagnostics')
UNSTEPPED = ('/diagnostics',)
"""Recorded topics not published once per measurement step (several publishers, own
stamps): a recording does not wait for them at its end."""
COMMAND_TOPIC = '/robot/pose_command'
REFERENCE_TOPIC = '/dob_controller/reference_velocity'
EVENTS_TOPIC = '/identification/events'
GLOBAL_TOPICS = ('/diagnostics',)
MATCH_WAIT_S = 5.0
"""Wall time a step run waits for its recording subscriptions to match before it starts."""
ROBOT_OUTPUTS = ('/robot/pose', '/robot/velocity', '/robot/joint_states')
"""Published by the robot at every step: a stamp skipped on them is a sample not received."""
CONTROLLER_OUTPUTS = ('/dob_controller/command_velocity', '/dob_controller/disturbance')
"""Published by the controller with every pose command, stamped alike."""

# name, default, unit, description  (also the --help table and the README's)
PARAMETERS = [
    ('experiment', 'multisine', '', "'multisine' (identification) or 'step' (closed-loop "
     'reference step)'),
    ('output_dir', 'recordings', '', 'directory of the MCAP files (created)'),
    ('file_prefix', '', '', "file name prefix; '' means 'ident' (multisine) or "
     "'step_<axis>' (step)"),
    ('emulator_node', 'robot_emulator', '', 'node whose parameters (limits, rate, figures) '
     "are read and recorded, in this node's namespace unless absolute; '' for a real robot"),
    ('wait_timeout_s', 30.0, 's', 'wall time to wait for measurements / the controller / '
     'the recorded topics to reach the end of a run'),
    ('poses', ['1', '2', '3', '4', '5', '6'], '', 'poses (numbers or names of '
     'config/poses.yaml) visited in order'),
    ('axes', [True, True, True], '', 'axes excited at each pose, one boolean each for x, y, '
     'z (e.g. [true, false, false]: x only)'),
    ('repetitions', 5, '', 'experiments per pose and axis'),
    ('rate_hz', 500.0, 'Hz', 'interface rate (taken from the emulator when it answers)'),
    ('period_samples', 1000, 'samples', 'multisine period; resolution rate_hz/period_samples'),
    ('f_min_hz', 0.5, 'Hz', 'lowest excited line'),
    ('f_max_hz', 50.0, 'Hz', 'highest excited line'),
    ('amplitude', 0.02, 'm/s or m', 'multisine peak (see amplitude_kind)'),
    ('amplitude_kind', 'velocity', '', "'velocity' (peak command velocity, m/s), 'position' "
     "(peak excursion, m) or 'line' (per-line velocity amplitude, m/s)"),
    ('n_periods', 3, '', 'measured periods per experiment'),
    ('transient_periods', 1, '', 'faded-in periods before them (discarded)'),
    ('fadeout_periods', 1, '', 'faded-out periods after them'),
    ('drift_velocity', 0.0, 'm/s', 'constant velocity under the multisine (keeps friction '
     'one-signed; the run is centred on the pose)'),
    ('drift_alternate', True, '', 'even repetitions drift the other way (-drift_velocity), '
     'so that direction-dependent effects average out'),
    ('move_speed', 0.1, 'm/s', 'peak TCP speed of the moves between poses'),
    ('move_rot_speed', 0.5, 'rad/s', 'peak rotation speed of the moves'),
    ('settle_s', 1.0, 's', 'hold time before each excitation'),
    ('max_speed', 1.0, 'm/s', 'speed limit used when no emulator answers'),
    ('workspace_min', [0.3, -0.7, 0.3], 'm', 'workspace box, low corner (no emulator)'),
    ('workspace_max', [1.35, 0.7, 1.4], 'm', 'workspace box, high corner (no emulator)'),
    ('frame_id', 'base_link', '', 'frame of the pose commands'),
    ('step_direction', [1.0, 0.0, 0.0], '', 'step: axis of the reference step as a unit '
     'vector: [1.0, 0.0, 0.0] x, [0.0, 1.0, 0.0] y, [0.0, 0.0, 1.0] z (the other way: a '
     'negative step_velocity)'),
    ('step_velocity', 0.0393, 'm/s', 'step: reference velocity after the step'),
    ('step_time_s', 2.0, 's', 'step: time of the step'),
    ('duration_s', 6.0, 's', 'step: the run ends after this time'),
    ('controller_node', 'dob_controller', '', 'step: node whose parameters are recorded, in '
     "this node's namespace unless absolute"),
]
RANGES = {'wait_timeout_s': (0.1, 3600.0), 'repetitions': (1, 1000), 'rate_hz': (1.0, 10000.0),
          'period_samples': (4, 1000000), 'f_min_hz': (0.0, 5000.0),
          'f_max_hz': (0.0, 5000.0), 'amplitude': (0.0, 10.0), 'n_periods': (1, 10000),
          'transient_periods': (0, 100), 'fadeout_periods': (0, 100),
          'drift_velocity': (-1.0, 1.0), 'move_speed': (1e-4, 10.0),
          'move_rot_speed': (1e-4, 10.0), 'settle_s': (0.0, 3600.0),
          'max_speed': (1e-4, 100.0), 'step_velocity': (-10.0, 10.0),
          'step_time_s': (0.0, 1e6), 'duration_s': (0.0, 1e6)}


def _stamp_from_cdr(data: bytes) -> int:
    """
    Header (or Clock) stamp of a serialised message.

    The first field after the 4-byte CDR encapsulation is a builtin_interfaces/Time for every
    recorded type.
    """
    if len(data) < 12:
        return 0
    little = data[1] == 1
    sec, nsec = struct.unpack_from('<iI' if little else '>iI', data, 4)
    return sec * 1_000_000_000 + nsec


def _make():
    import numpy as np
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange,
                                    ParameterDescriptor)
    from rclpy.client import Client
    from rclpy.node import Node
    from rclpy.parameter import parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from dob_control import experiment_plan as ep
    from dob_control.multisine import MultisineDesign
    from dob_control.recording import (Recorder, StampDrain, message_class,
                                       output_dir_problem)

    TYPES = {'/robot/pose': 'geometry_msgs/msg/PoseStamped',
             '/robot/pose_command': 'geometry_msgs/msg/PoseStamped',
             '/robot/velocity': 'geometry_msgs/msg/TwistStamped',
             '/robot/joint_states': 'sensor_msgs/msg/JointState',
             '/dob_controller/command_velocity': 'geometry_msgs/msg/TwistStamped',
             '/dob_controller/reference_velocity': 'geometry_msgs/msg/TwistStamped',
             '/dob_controller/disturbance': 'geometry_msgs/msg/Vector3Stamped',
             '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}

    class Identification(Node):

        def __init__(self):
            super().__init__('identification')
            self.exit_code = None      # set when the run ends (0) or fails
            self.recorder = None
            self._last_stamp = -1
            self._latest_stamp = 0
            self._origin = None
            self._wall0 = time.monotonic()
            self._last_pose_wall = None             # wall time of the newest /robot/pose
            self._steps = 0
            for name, default, unit, text in PARAMETERS:
                desc = ParameterDescriptor(
                    description=f'{text}' + (f' [{unit}]' if unit else '') +
                    ' (read-only: set at start)', read_only=True,
                    dynamic_typing=name == 'poses')
                lo_hi = RANGES.get(name)
                if lo_hi and isinstance(default, int):
                    desc.integer_range = [IntegerRange(from_value=lo_hi[0], to_value=lo_hi[1],
                                                       step=0)]
                elif lo_hi:
                    desc.floating_point_range = [FloatingPointRange(
                        from_value=float(lo_hi[0]), to_value=float(lo_hi[1]), step=0.0)]
                try:
                    self.declare_parameter(name, default, desc)
                except Exception as err:  # noqa: BLE001 - wrong type or out of range
                    given = self._parameter_overrides.get(name)
                    given = given.value if given is not None else '?'
                    if lo_hi and type(err).__name__ == 'InvalidParameterValueException':
                        self._fail(2, f'parameter {name}: {given!r} is out of range '
                                      f'(allowed {lo_hi[0]}..{lo_hi[1]})')
                    kind = {int: 'an integer', float: 'a number with a decimal point '
                            '(1.0, not 1)', str: 'a string', bool: 'true or false',
                            list: 'a list'}.get(type(default), type(default).__name__)
                    self._fail(2, f'parameter {name}: {given!r} is not {kind}')
            self.p = {name: self.get_parameter(name).value for name, *_ in PARAMETERS}
            v = self.p['poses']                     # poses:=[1,4] and poses:="['1','4']"
            self.p['poses'] = [str(x) for x in (v if isinstance(v, (list, tuple)) else [v])]
            # axes as booleans and the step as a direction: what survives a YAML dump and
            # reload (rcl reads a bare y as a boolean, PyYAML writes the string y bare)
            try:
                self.p['axes'] = ep.axes_from_mask(self.p['axes'])
                self.p['step_axis'] = ep.axis_of_direction(self.p['step_direction'])
            except ValueError as err:
                self._fail(2, str(err))
            self._recent = deque(maxlen=256)        # (topic, stamp, data) of the last steps
            self._seen: dict = {}                   # topic -> newest stamp delivered
            self._written: dict = {}                # topic -> newest stamp recorded
            self._gaps: dict = {}                   # topic -> samples missing in between
            self._distinct: dict = {}               # topic -> distinct stamps recorded
            self._finishing = []                    # (Recorder, StampDrain, wall deadline)
            self._all_done = False
            self._window_start = None               # first stamp the open recorder takes
            self._window_end = None                 # last one (a step run, once known)
            self._validate()                        # before waiting for anything
            self.qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
            # the recording subscriptions buffer ~2 s of a 500 Hz robot's traffic, so a
            # recorder descheduled on a busy machine catches up instead of losing messages
            self.record_qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                                         history=HistoryPolicy.KEEP_ALL)
            self.out_dir = Path(self.p['output_dir'])
            self._raw_subs = []
            self.events = self.create_publisher(String, self._ros(EVENTS_TOPIC), self.qos)
            self.emulator_params = self._read_parameters(self.p['emulator_node'],
                                                         float(self.p['wait_timeout_s']))
            if self.p['experiment'] == 'multisine':
                self._setup_multisine()
            else:
                self._setup_step()
            self._watchdog = self.create_timer(1.0, self._check_alive)

        def _validate(self):
            """
            Refuse (exit 2, one line) every parameter value that is wrong whatever the robot.

            Checked before the node waits for the emulator or the controller.
            """
            p = self.p
            if p['experiment'] not in ('multisine', 'step'):
                self._fail(2, f"experiment must be 'multisine' or 'step', got "
                              f"{p['experiment']!r}")
            why = output_dir_problem(p['output_dir'])
            if why:
                self._fail(2, f"output_dir {p['output_dir']!r}: {why}")
            if '/' in p['file_prefix']:
                self._fail(2, f"file_prefix {p['file_prefix']!r}: a file name prefix, without "
                              "'/' (the directory is output_dir)")
            if p['experiment'] == 'step':
                if not (p['duration_s'] > p['step_time_s'] >= 0):
                    self._fail(2, 'need duration_s > step_time_s >= 0, got '
                                  f"{p['duration_s']} and {p['step_time_s']}")
                return
            try:
                ep.select_poses(ep.load_poses(), list(p['poses']))
                ep.check_axes(p['axes'])
                self._design(float(p['rate_hz']))
            except ValueError as err:
                self._fail(2, f'bad identification parameters: {err}')

        def _design(self, rate: float) -> 'MultisineDesign':
            p = self.p
            return MultisineDesign(
                rate_hz=rate, period_samples=int(p['period_samples']),
                f_min_hz=float(p['f_min_hz']), f_max_hz=float(p['f_max_hz']),
                amplitude=float(p['amplitude']), amplitude_kind=p['amplitude_kind'],
                n_periods=int(p['n_periods']), transient_periods=int(p['transient_periods']),
                fadeout_periods=int(p['fadeout_periods']),
                drift_velocity=float(p['drift_velocity']))

        # ---- helpers ------------------------------------------------------------------
        def _fail(self, code: int, message: str):
            """
            End the run with ``code``.

            2 (a refusal) is one line ``identification: error: MESSAGE`` on stderr (printed by
            `entry.run_node`), 1 an error in the log.
            """
            self.exit_code = code
            if code == 2:
                raise SystemExit(message)
            self.get_logger().error(message)
            raise SystemExit(code)

        def _read_parameters(self, node_name: str, timeout: float, early: bool = True) -> dict:
            """
            All parameters of ``node_name`` through its parameter services ({} if absent).

            Every wait here looks at Ctrl-C (`entry.Interrupted`), so the node stops at once
            also while it waits for the graph.
            """
            if not node_name:
                return {}
            node_name = self._node_name(node_name)
            # wait until the node is in the graph; give up early when the robot's topics are
            # up without it for a while (a real robot: nothing to read)
            deadline = time.monotonic() + timeout
            seen_robot_at = [None]

            def present():
                names = {(ns.rstrip('/') + '/' + n) for n, ns in
                         self.get_node_names_and_namespaces()}
                if node_name in names:
                    return True
                if early and self.count_publishers(self._ros('/robot/pose')) > 0:
                    seen_robot_at[0] = seen_robot_at[0] or time.monotonic()
                    return time.monotonic() - seen_robot_at[0] > 3.0
                return False

            entry.wait_until(present, timeout)
            client = AsyncParameterClient(self, node_name)
            try:
                left = max(deadline - time.monotonic(), 0.5)
                if not entry.wait_until(client.services_are_ready, left):
                    self.get_logger().info(f'{node_name} does not answer: its parameters are '
                                           'not used or recorded')
                    return {}
                fut = client.list_parameters()
                if not entry.spin_until_done(self, fut, timeout) or fut.result() is None:
                    return {}
                names = list(fut.result().result.names)
                fut = client.get_parameters(names)
                if not entry.spin_until_done(self, fut, timeout) or fut.result() is None:
                    return {}
                return {n: parameter_value_to_python(v)
                        for n, v in zip(names, fut.result().values)}
            finally:            # its six clients would stay in every wait of the run
                for c in list(vars(client).values()):
                    if isinstance(c, Client):
                        self.destroy_client(c)

        def _settings(self, **extra) -> dict:
            s = {'experiment': self.p['experiment'], 'node': '/identification',
                 'parameters': self.p, 'emulator_node': self.p['emulator_node'],
                 'emulator_parameters': self.emulator_params,
                 'created_wall_time': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()),
                 'command_semantics': 'a pose command stamped t_k answers measurement step k '
                                      'and holds over [t_k, t_k+1)'}
            for k in ('preset', 'pose', 'seed', 'lockstep', 'rate_hz', 'delay_s', 'kp', 'ki',
                      'm1', 'b1', 'm2', 'b2', 'k_spring'):
                if k in self.emulator_params:
                    s[f'emulator_{k}'] = self.emulator_params[k]
            s.update(extra)
            return s

        def _record_raw(self, topic, data):
            """
            Write a message of a recorded topic.

            Into the recording whose window holds its stamp (a finishing one up to its end stamp,
            else the open one from its first stamp), and counted towards the end of the finishing
            ones.
            """
            if topic in UNSTEPPED:
                st = _stamp_from_cdr(data) or self._latest_stamp
                rec = self.recorder or (self._finishing[-1][0] if self._finishing else None)
                if rec is not None:
                    rec.write_serialized(topic, TYPES[topic], data, st)
                return
            # logged at its own stamp, 0 included: the lockstep emulator's resting state,
            # repeated until the run starts, must not take the stamp of a later step
            st = _stamp_from_cdr(data)
            if st > self._seen.get(topic, -1):
                self._seen[topic] = st
            self._count_gap(topic, st)
            for rec, drain, _ in self._finishing:
                if st <= drain.end_ns:
                    rec.write_serialized(topic, TYPES[topic], data, st)
                    break
            else:
                if self.recorder is not None and st >= self._window_start and (
                        self._window_end is None or st <= self._window_end):
                    self.recorder.write_serialized(topic, TYPES[topic], data, st)
                else:
                    self._recent.append((topic, st, data))
            if self._finishing:
                for _, drain, _ in self._finishing:
                    drain.note(topic, st)
                self._close_drained()

        def _open(self, path, metadata, start_ns):
            """
            Open the recording of a run whose first stamp is ``start_ns``.

            What already arrived of it is written first.
            """
            self.recorder = Recorder(path, metadata=metadata)
            self._window_start = start_ns
            for topic, st, data in self._recent:
                if st >= start_ns:
                    self.recorder.write_serialized(topic, TYPES[topic], data, st)
            self._recent.clear()

        def _finish(self, end_ns, topics):
            """
            End the run of the open recording at ``end_ns``.

            Keep it open until every one of ``topics`` that is published has delivered that stamp.
            """
            rec, self.recorder = self.recorder, None
            if rec is None:
                return
            expected = [t for t in topics if t not in UNSTEPPED and
                        (t in self._seen or self.count_publishers(self._ros(t)) > 0)]
            drain = StampDrain(end_ns, expected, self._seen)
            deadline = time.monotonic() + float(self.p['wait_timeout_s'])
            self._finishing.append((rec, drain, deadline))
            self._close_drained()

        def _close_drained(self):
            keep = []
            for rec, drain, deadline in self._finishing:
                if drain.complete:
                    rec.close()
                    self._closed_recording(rec)
                elif time.monotonic() > deadline:
                    rec.close()
                    self._fail(1, f'{rec.path} finalised without the end of the run: '
                                  f'{drain.describe_missing()} did not reach '
                                  f'{drain.end_ns * 1e-9:.3f} s within wait_timeout_s '
                                  f"{self.p['wait_timeout_s']:g} s")
                else:
                    keep.append((rec, drain, deadline))
            self._finishing = keep
            if self._all_done and not self._finishing and self.recorder is None:
                self.exit_code = 0
                raise SystemExit(0)

        def _count_gap(self, topic, st):
            """
            Count samples of a per-step topic that never arrived.

            Stamps of the robot's outputs are one period apart; a repeat or an older stamp is
            no gap. Distinct stamps are counted on every topic (the controller's outputs are
            compared with its pose commands when the recording closes).
            """
            last = self._written.get(topic)
            if last is not None and st <= last:
                return
            self._written[topic] = st
            self._distinct[topic] = self._distinct.get(topic, 0) + 1
            if last is not None and topic in ROBOT_OUTPUTS:
                period = 1e9 / float(self.emulator_params.get('rate_hz', self.p['rate_hz']))
                skipped = int(round((st - last) / period)) - 1
                if skipped > 0:
                    self._gaps[topic] = self._gaps.get(topic, 0) + skipped

        def _closed_recording(self, rec):
            self.get_logger().info(f'recorded {rec.path} ({rec.message_count} messages, '
                                   f'{rec.bytes_written / 1e6:.2f} MB)')
            gaps, self._gaps, self._written = self._gaps, {}, {}
            counts, self._distinct = self._distinct, {}
            for topic in CONTROLLER_OUTPUTS:
                # published with every pose command: a stamp missing on them is a sample lost
                lost = counts.get(COMMAND_TOPIC, 0) - counts.get(topic, 0)
                if topic in counts and lost > 0:
                    gaps[topic] = lost
            if gaps:
                # a robot output skipped in lockstep is a sample the recorder lost (a real-time
                # robot skips missed periods; a controller may skip a step it holds): said in
                # one line here, and counted again by `dob-analyze steps`
                text = ', '.join(f'{t} {n}' for t, n in sorted(gaps.items()))
                self.get_logger().warning(f'{rec.path}: stamps skipped inside the run ({text})')

        def _ros(self, topic: str) -> str:
            """
            Return the ROS name of a recorded topic.

            Relative to this node's namespace (so that ``-r __ns:=/arm1`` moves the experiment with
            its cell), ``/diagnostics`` global, the events private. Recordings keep the
            root-namespace names of the interface (``/robot/pose``): a cell records the same file
            whatever its namespace.
            """
            if topic in GLOBAL_TOPICS:
                return topic
            if topic == EVENTS_TOPIC:
                return '~/events'
            return topic.lstrip('/')

        def _node_name(self, name: str) -> str:
            """Return a node name as given (absolute) or resolved in this node's namespace."""
            if name.startswith('/'):
                return name
            return f"{self.get_namespace().rstrip('/')}/{name}"

        def _subscribe_raw(self, topics):
            for topic in topics:
                cls = message_class(TYPES[topic])
                self._raw_subs.append(self.create_subscription(
                    cls, self._ros(topic), lambda data, t=topic: self._record_raw(t, data),
                    self.record_qos, raw=True))

        def _event(self, payload: dict):
            data = serialize_message(String(data=json.dumps(payload)))
            self.events.publish(data)
            if self.recorder is not None:
                self.recorder.write_serialized(EVENTS_TOPIC, String, data,
                                               payload.get('stamp_ns') or self._latest_stamp)

        def _check_alive(self):
            if self._finishing:
                self._close_drained()
            quiet = (time.monotonic() - self._last_pose_wall
                     if self._last_pose_wall is not None else 0.0)
            if quiet > self.p['wait_timeout_s'] and not self._all_done:
                self._fail(1, f'the robot stopped publishing /robot/pose {quiet:.0f} s ago '
                              f'(wait_timeout_s {self.p["wait_timeout_s"]:g} s), last stamp '
                              f'{self._latest_stamp * 1e-9:.3f} s: the recording is finalised '
                              'with what arrived')
            if self._last_stamp < 0 and time.monotonic() - self._wall0 > self.p['wait_timeout_s']:
                self._fail(1, 'no measurement on /robot/pose within '
                              f"{self.p['wait_timeout_s']:g} s: is the robot (emulator) up?")

        # ---- multisine ----------------------------------------------------------------
        def _limits(self) -> ep.Limits:
            e = self.emulator_params
            return ep.Limits(float(e.get('max_speed', self.p['max_speed'])),
                             tuple(e.get('workspace_min', self.p['workspace_min'])),
                             tuple(e.get('workspace_max', self.p['workspace_max'])))

        def _setup_multisine(self):
            p = self.p
            rate = float(self.emulator_params.get('rate_hz', p['rate_hz']))
            try:
                design = self._design(rate)
                poses = ep.select_poses(ep.load_poses(), list(p['poses']))
                if int(p['repetitions']) < 1:
                    raise ValueError('repetitions must be >= 1')
            except ValueError as err:
                self._fail(2, f'bad identification parameters: {err}')
            self.plan = ep.PlanSettings(
                poses=poses, axes=ep.check_axes(p['axes']),
                repetitions=int(p['repetitions']),
                design=design, alternate_drift=bool(p['drift_alternate']),
                move_speed=float(p['move_speed']),
                move_rot_speed=float(p['move_rot_speed']), settle_s=float(p['settle_s']),
                prefix=p['file_prefix'] or 'ident')
            self.limits = self._limits()
            problems = ep.check_plan(self.plan, self.limits)
            if problems:
                for why in problems:
                    self.get_logger().error(f'refused: {why}')
                self._fail(2, "the excitation does not fit the robot's limits "
                              f'(max_speed {self.limits.max_speed:g} m/s, workspace '
                              f'{list(self.limits.workspace_min)}..'
                              f'{list(self.limits.workspace_max)}); nothing was moved')
            emu_pose = self.emulator_params.get('pose')
            if emu_pose is not None and len(poses) == 1 and str(emu_pose) not in (
                    str(poses[0].number), poses[0].name):
                self.get_logger().warn(
                    f'the emulator runs pose {emu_pose!r} but the plan is for '
                    f'{poses[0].label} ({poses[0].name}): the files are named after the plan')
            self.sequencer = ep.Sequencer(self.plan, rate)
            self.n_exp = len(self.sequencer.experiments)
            self.cmd_pub = self.create_publisher(PoseStamped, self._ros(COMMAND_TOPIC), self.qos)
            self.create_subscription(PoseStamped, self._ros('/robot/pose'),
                                     self._on_pose_multisine, self.qos)
            self._subscribe_raw(TOPICS_ROBOT[1:])   # /robot/pose is recorded from its callback
            self._pose_cls = PoseStamped
            est = self.sequencer.total_steps() / rate
            self.get_logger().info(
                f'multisine identification: {self.n_exp} experiments ({len(poses)} poses x '
                f'{len(self.plan.axes)} axes x {self.plan.repetitions}), {design.lines().size} '
                f'lines {design.frequencies_hz()[0]:g}..{design.frequencies_hz()[-1]:g} Hz, '
                f'peak {self.sequencer.multisine.peak_velocity():.4g} m/s; about {est:.0f} s of '
                f'robot time; files in {self.out_dir}/')

        def _on_pose_multisine(self, msg):
            self._last_pose_wall = time.monotonic()
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if self.recorder is not None:
                self.recorder.write('/robot/pose', msg, stamp)
            if stamp <= self._last_stamp:
                return                       # a step already answered (resting republish)
            first = self._last_stamp < 0
            self._last_stamp = self._latest_stamp = stamp
            pos = np.array([msg.pose.position.x, msg.pose.position.y, msg.pose.position.z])
            quat = np.array([msg.pose.orientation.x, msg.pose.orientation.y,
                             msg.pose.orientation.z, msg.pose.orientation.w])
            if first:
                n_pub = self.count_publishers(self._ros('/robot/pose'))
                if n_pub > 1:
                    self._fail(1, f'{n_pub} publishers on /robot/pose: more than one robot '
                                  'on this ROS domain; refusing to command')
                why = ep.check_plan(self.plan, self.limits, start_position=pos)
                if why:
                    for w in why:
                        self.get_logger().error(f'refused: {w}')
                    self._fail(2, 'refused before moving')
            cmd = self.sequencer.step(stamp, pos, quat)
            if cmd is None or self._all_done:
                return
            for kind, arg in cmd.actions:
                if kind == 'begin':
                    self._begin(arg, stamp)
                elif kind == 'event':
                    self._event(arg)
            out = self._pose_cls()
            out.header.stamp.sec, out.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            out.header.frame_id = self.p['frame_id']
            (out.pose.position.x, out.pose.position.y,
             out.pose.position.z) = (float(v) for v in cmd.position)
            (out.pose.orientation.x, out.pose.orientation.y, out.pose.orientation.z,
             out.pose.orientation.w) = (float(v) for v in cmd.orientation)
            data = serialize_message(out)
            self.cmd_pub.publish(data)
            self._steps += 1
            if self.recorder is not None:
                self.recorder.write_serialized(COMMAND_TOPIC, self._pose_cls, data, stamp)
            for kind, arg in cmd.actions:
                if kind == 'end':
                    self._end(arg, stamp)
                elif kind == 'done':
                    self._done()

        def _begin(self, exp, stamp):
            path = self.out_dir / (exp.file_stem(self.plan.prefix) + '.mcap')
            ms = self.sequencer.multisine_for(exp)
            d = ms.design
            settings = self._settings(
                pose=exp.pose.label, pose_name=exp.pose.name, pose_number=exp.pose.number,
                axis=exp.axis, repetition=exp.repetition, index=exp.index,
                of=self.n_exp, design={k: getattr(d, k) for k in d.__dataclass_fields__},
                lines=d.lines().tolist(), line_amplitude=ms.line_amplitude,
                limits={'max_speed': self.limits.max_speed,
                        'workspace_min': list(self.limits.workspace_min),
                        'workspace_max': list(self.limits.workspace_max)})
            self._open(path, settings, stamp)
            left = self.sequencer.total_steps() / self.sequencer.rate_hz
            done_exp = exp.index - 1
            elapsed = time.monotonic() - self._wall0
            per_step = elapsed / max(self._steps, 1)
            remaining_steps = (self.n_exp - done_exp) * (
                self.sequencer.total_steps() / max(self.n_exp, 1))
            self.get_logger().info(
                f'experiment {exp.index} of {self.n_exp}: {exp.pose.label} ({exp.pose.name}) '
                f'axis {exp.axis} repetition {exp.repetition} -> {path}; about '
                f'{remaining_steps / self.sequencer.rate_hz:.0f} s of robot time left'
                + (f', ~{remaining_steps * per_step:.0f} s wall' if self._steps > 100 else '')
                + f' (whole run {left:.0f} s robot time)')

        def _end(self, exp, stamp):
            self.get_logger().info(f'experiment {exp.index} of {self.n_exp} ends at '
                                   f'{stamp * 1e-9:.3f} s')
            self._finish(stamp, TOPICS_ROBOT[1:])  # /robot/pose is written in step already

        def _done(self):
            self.get_logger().info(f'all {self.n_exp} experiments done')
            self._all_done = True
            self._close_drained()

        # ---- step -----------------------------------------------------------------------
        def _setup_step(self):
            p = self.p
            self.controller_params = self._read_parameters(p['controller_node'],
                                                           float(p['wait_timeout_s']),
                                                           early=False)
            if not self.controller_params and p['controller_node']:
                self.get_logger().warn(f"{p['controller_node']} did not answer within "
                                       f"{p['wait_timeout_s']:g} s: its settings are not "
                                       'recorded')
            why = ep.reference_timeout_problem(
                self.controller_params.get('reference_timeout_s'), float(p['duration_s']),
                p['controller_node'])
            if why:
                self._fail(2, f'refused: {why}')
            prefix = p['file_prefix'] or f"step_{p['step_axis']}"
            path = self.out_dir / f'{prefix}.mcap'
            self._open(path, start_ns=-1, metadata=self._settings(
                controller_node=p['controller_node'],
                controller_parameters=self.controller_params,
                step_axis=p['step_axis'], step_velocity=p['step_velocity'],
                step_time_s=p['step_time_s'], duration_s=p['duration_s'],
                **{f'controller_{k}': v for k, v in self.controller_params.items()
                   if k in ('nominal_model', 'tau_n', 'q_cutoff_hz', 'kpn', 'kin', 'mrn',
                            'brn', 'enabled', 'axes', 'reference_timeout_s')}))
            self.ref_pub = self.create_publisher(TwistStamped, self._ros(REFERENCE_TOPIC),
                                                 self.qos)
            self._subscribe_raw(TOPICS_STEP)
            self.create_subscription(PoseStamped, self._ros('/robot/pose'), self._on_pose_step,
                                     self.qos)
            self._zero_sent = False
            self._match_wait_since = None
            self._step_due = False
            self.create_timer(0.2, self._send_reference)
            self.get_logger().info(
                f"step experiment: Vr {p['step_velocity']:g} m/s along {p['step_axis']} at "
                f"{p['step_time_s']:g} s, until {p['duration_s']:g} s -> {path}")

        def _reference(self, stamp_ns: int, value: float):
            msg = TwistStamped()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns),
                                                                    1_000_000_000)
            msg.header.frame_id = self.p['frame_id']
            setattr(msg.twist.linear, self.p['step_axis'], float(value))
            data = serialize_message(msg)
            self.ref_pub.publish(data)
            if self.recorder is not None:
                self.recorder.write_serialized(REFERENCE_TOPIC, TwistStamped, data, stamp_ns)

        def _send_reference(self):
            if self.ref_pub.get_subscription_count() == 0 or self._step_due:
                return
            if not self._zero_sent and not all(
                    sub.get_publisher_count() > 0 for sub in self._raw_subs
                    if sub.topic_name not in GLOBAL_TOPICS):
                # the run starts with the first reference: give the recorder's subscriptions
                # up to MATCH_WAIT_S to match every publisher first (a topic nobody publishes,
                # e.g. a controller without the observer's outputs, does not hold it longer)
                self._match_wait_since = self._match_wait_since or time.monotonic()
                if time.monotonic() - self._match_wait_since < MATCH_WAIT_S:
                    return
            if not self._zero_sent:
                self._reference(0, 0.0)
                self._zero_sent = True
            origin = self._origin or 0
            self._reference(origin + int(round(self.p['step_time_s'] * 1e9)),
                            self.p['step_velocity'])

        def _on_pose_step(self, msg):
            self._last_pose_wall = time.monotonic()
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if stamp <= self._last_stamp:
                return
            self._last_stamp = self._latest_stamp = stamp
            step_ns = int(round(self.p['step_time_s'] * 1e9))
            if self._origin is None:
                self._origin = 0 if stamp < step_ns else stamp
                if self._origin == 0 and not self._zero_sent and stamp > 0:
                    self.get_logger().warn(f'the robot is already at {stamp * 1e-9:.3f} s '
                                           'before the reference was sent')
            if self._window_end is None:
                # the run ends on the first sample past duration_s: a message of another
                # topic stamped later may arrive before that pose does, and is no part of it
                period = int(round(1e9 / float(self.emulator_params.get('rate_hz',
                                                                        self.p['rate_hz']))))
                self._window_end = self._origin + int(round(self.p['duration_s'] * 1e9)) + \
                    period
            t = stamp - self._origin
            if t >= step_ns and not self._step_due:
                if not self._zero_sent:
                    self._fail(1, f'simulated time passed step_time_s '
                                  f"({self.p['step_time_s']:g} s) before the controller "
                                  'subscribed to the reference: start this node first')
                self._step_due = True
            if t > int(round(self.p['duration_s'] * 1e9)) and not self._all_done:
                # the run's last stamp: the recording ends when every topic has reached it
                self.get_logger().info(f'step experiment: run ends at {stamp * 1e-9:.3f} s')
                self._all_done = True
                self._finish(min(stamp, self._window_end), TOPICS_STEP)

        # ---- shutdown -------------------------------------------------------------------
        def close(self):
            """
            Finalise every open recording at once (Ctrl-C, failure, or the end of the run).

            No waiting here, whatever has arrived is kept.
            """
            recs = [r for r, _, _ in getattr(self, '_finishing', [])]
            self._finishing = []
            if getattr(self, 'recorder', None) is not None:
                recs.append(self.recorder)
                self.recorder = None
            for rec in recs:
                rec.close()
                if self.exit_code is None:
                    self.get_logger().warn(f'interrupted: {rec.path} finalised with '
                                           f'{rec.message_count} messages')

    return Identification


def main(argv=None) -> int:
    """Run the node; the exit status is the module docstring's (0, 1, 2, 130, 143)."""
    holder = {}

    def factory():
        cls = _make()
        node = cls.__new__(cls)
        holder['node'] = node
        try:
            cls.__init__(node)
        except BaseException:
            if hasattr(node, 'recorder'):
                node.close()             # a recording opened before the failure or Ctrl-C
            raise
        return node

    from dob_control.nodes.entry import allowed_range
    rows = [(name, default, unit, text, allowed_range(*RANGES.get(name, (None, None)), unit),
             True) for name, default, unit, text in PARAMETERS]
    code = run_node(factory, 'identification', __doc__.strip().split('\n\n')[0], rows, argv)
    node = holder.get('node')
    if node is not None and node.exit_code is not None:
        return node.exit_code
    return code


if __name__ == '__main__':
    sys.exit(main())
