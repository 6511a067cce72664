"""
``robot_emulator``: the robot behind its Cartesian position interface (docs/reference.md §1, §5).

A thin rclpy shell around ``robot_emulator.emulator.Emulator`` (ROS-free core).

Interfaces (defaults, remappable)
---------------------------------
Topic names are relative to the node's namespace (``-r __ns:=/arm1`` gives
``/arm1/robot/pose`` ...) and the service private; ``/diagnostics`` and ``/clock`` are global,
as in the ROS ecosystem (the status is named ``robot_emulator``, in a namespace
``arm1/robot_emulator``). Several lockstep cells on one domain each publish ``/clock``: none
of this package's nodes reads it (they go by message stamps); a sim-time consumer of one cell
needs its own domain. In the root namespace:

- sub ``/robot/pose_command`` geometry_msgs/PoseStamped, frame ``base_link``: TCP position
  command. Its orientation must be a finite unit quaternion but is otherwise not used: the
  emulator holds the orientation of the selected pose.
- pub ``/robot/pose`` PoseStamped (reported TCP pose: motor-side position, + noise and
  quantisation in the realistic preset), ``/robot/velocity`` TwistStamped (linear = measured
  TCP velocity: the motor-side, collocated velocity of the two-mass model; angular = 0),
  ``/robot/joint_states`` JointState (joint_1..joint_6 by IK, rad and rad/s),
  ``/diagnostics`` DiagnosticArray (status, rejected commands, faults, timing; about 1 Hz and
  at most every 0.2 s on a new event), ``/clock`` rosgraph_msgs/Clock (lockstep only).
- service ``~/reset`` std_srvs/Trigger: clears a latched fault (``fault_reaction:=fault``);
  the next command is differenced against the pose reported at the reset.
- QoS: every topic reliable, keep-last 10, volatile (a best-effort subscriber matches too).

Timing and latency (the contract clients rely on)
-------------------------------------------------
Step ``k`` has simulated time ``t_k = k T`` (lockstep; real time: wall-clock ``t_0 + k T``),
``T = 1/rate_hz``, and every output of step ``k`` carries the stamp ``t_k``. The command a
client sends after seeing the outputs of step ``k`` is the position command ``p_k`` for the
period ``[t_k, t_{k+1})``: the command velocity ``Vi_k = (p_k - p_{k-1})/T`` is held over
that period (ZOH), then delayed by ``delay_s``. The first command's predecessor ``p_{-1}``
is the resting reported pose.

LATENCY: with ``Vi_k`` indexed by the stamp ``t_k`` it answers, the reported velocity at
stamp ``t_n`` is exactly the continuous ``Td R`` response to the ZOH signal
``Vi(t) = Vi_k on [t_k, t_{k+1})``, sampled at ``t_n`` (linear preset). Against the
convention that ``p_k`` is the position to reach AT ``t_k`` (velocity ``(p_k - p_{k-1})/T``
over ``[t_{k-1}, t_k)``), this is ONE WHOLE SAMPLE of extra latency (``z^-1``), on top of
``Td`` and the ZOH's half sample. With the defaults (3 ms = 1.5 T at 500 Hz) the command
answering stamp ``t_k`` first changes the reported velocity at stamp ``t_{k+2}``. In the
realistic preset the reported velocity is the low-pass finite difference of the reported
position (``velocity_filter``), which adds its own lag (half a sample for the difference,
about ``1/(2 pi velocity_filter_hz)`` for the filter, ~1 ms + 1 ms at the defaults).

Lockstep (``lockstep:=true``): publish ``/clock`` and the outputs of step ``k``, wait for
one pose command, advance exactly one period, publish step ``k + 1``. Until the first
command the resting state of step 0 is republished every 50 ms wall with the SAME stamp
(late joiners see it; a client answers each distinct stamp once). A command answers the step
whose outputs were published last; if none comes within ``lockstep_timeout_s`` (wall) the
last command is held (``Vi = 0``), the step advances and ``/diagnostics`` reports it. A
command with a stamp older than the current step (or not after the last accepted stamp) is
rejected and does not answer the step. Same parameters and commands give identical outputs
bit for bit (``seed`` seeds the noise).

Real time (default): a dedicated thread wakes at absolute deadlines ``t_0 + k T``
(monotonic clock), takes every command received since the previous period (each is
validated; the latest valid one is applied; none: hold), advances and publishes; a
wake-up later than one period counts missed periods
(they are stepped holding the command, so simulated time stays on the wall clock). If no
command arrives for ``command_timeout_s`` after the stream started, the watchdog holds
position and reports on ``/diagnostics`` until commands resume.

Bad input: see ``robot_emulator.safety`` (codes, reactions ``reject``/``fault``); each
rejection is logged (at most once per second per code, with a count of suppressed lines) and
counted on ``/diagnostics``. Parameters: every one declared with a descriptor (description
with unit, range, read-only when a restart is needed); invalid values are refused with a
reason naming the value and the allowed range. Figures changed at run time rebuild the
discretisation keeping the state.

Limits (``workspace``, ``joint_limits``, ``singularity``): a target is checked at its own
joint configuration (continuous, damped IK: the arm never changes branch), and refused with
a line naming the limit, the value and what is allowed. The robot then holds the last
accepted command, on the valid side of the limit up to the inner loop's own settling (the PI
loop undershoots a sudden stop: 12 ms times the speed back, 1.4 mm at 0.1185 m/s). Back-out:
at or beyond a limit every command that is no worse than both the reported pose and the last
accepted command is accepted (leading away from the limit, back toward the last accepted
command, or equal to the reported position), with ``fault_reaction`` ``reject`` and with
``fault`` after ``~/reset``; see ``robot_emulator.kinematic_limits`` for the rule,
``min_sigma``'s choice, and the reach of each pose (``python -m
robot_emulator.kinematic_limits``; table in ``--help``).

Clock: the emulator owns time (lockstep: it publishes ``/clock``; real time: the wall
clock), so ``use_sim_time`` true is refused, at start (exit status 2) and at run time.

/diagnostics keys: mode, step, sim_time_s, pose, preset, fault, last_rejection, held_at_limit
(the last workspace / joint_limits / singularity refusal, until a command inside every limit is
accepted), lockstep_timeouts, watchdog, missed_periods, periods, period_lateness_us_p50/_p99
(whole run, 10 us bins), period_lateness_us_max_all, compute_us_p50/_p99/_max (last 5000
steps), dynamics_rebuilds, count_<code> per rejection code. The status message names the last
rejection's code and reason, and the limit the robot is held at when that rejection is another
(at a limit, a client that moves on is refused for 'speed': a jump from the held command).
"""
from __future__ import annotations

from dob_control.nodes import entry  # noqa: F401 - SIGINT/SIGTERM handled before the heavy imports

import os  # noqa: I100 - entry comes first on purpose (above)
import re
import sys
import threading
import time
from collections import deque

import numpy as np
import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rcl_interfaces.msg import ParameterType as PT
from rclpy.callback_groups import CallbackGroup
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from .arm_model import JOINT_NAMES
from .emulator import EFFECTS, PRESETS, Config, Emulator, load_poses
from .kinematic_limits import __doc__ as _LIMITS_DOC
from .safety import Command, RateLimiter

PUBLISHER_DEPTH = 5000
QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                 depth=10, durability=DurabilityPolicy.VOLATILE)
PUB_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                     depth=PUBLISHER_DEPTH, durability=DurabilityPolicy.VOLATILE)
"""The outputs' writer keeps the last 10 s of samples at 500 Hz (KEEP_LAST never blocks the
loop): a reliable reader starved of CPU (a recorder beside the loop on a busy machine, seconds
behind the lockstep traffic) still receives every sample; with depths of 10 and then 500 one
lost tens of them. Readers keep their own depth."""
RESTING_REPUBLISH_S = 0.05
LATENESS_BIN_US = 10.0
LATENESS_BINS = 5001  # 0 .. 50 ms, the last bin collects everything later

# name: (description with unit, range (lo, hi) or choices, read_only)
_D = Config()
PARAMS = {
    'rate_hz': ('interface rate, Hz', (50.0, 2000.0), True),
    'delay_s': ('delay Td between external and internal controller, s', (0.0, 0.05), True),
    'kp': ('inner PI proportional gain kp (force per m/s)', (1e-3, 1e6), False),
    'ki': ('inner PI integral gain ki (force per m)', (0.0, 1e8), False),
    'm1': ('motor-side task-space mass M1 at every pose, kg', (1e-3, 1e5), False),
    'b1': ('motor-side damping B1, N s/m', (0.0, 1e6), False),
    'm2': ('link-side mass M2 at pose 1 (scaled by the operational-space inertia), kg',
           (1e-3, 1e5), False),
    'b2': ('link-side damping B2, N s/m', (0.0, 1e6), False),
    'k_spring': ('spring stiffness k at pose 1 (scaled by the joint stiffness through J), '
                 'N/m', (1.0, 1e9), False),
    'substeps': ('sub-steps per period over which friction/cogging forces are held', (1, 64),
                 True),
    'pose': ('starting pose: name or number 1..6 from config/poses.yaml (1 = nominal)', None,
             True),
    'preset': ("'linear' (every effect off) or 'realistic' (all on); sets the defaults of "
               'the effect switches', tuple(PRESETS), True),
    'friction': ('joint Coulomb+Stribeck+viscous friction on/off', None, False),
    'cogging': ('motor cogging and reducer torque ripple on/off', None, False),
    'coupling': ('axis coupling (off-diagonal task inertia/stiffness) on/off', None, False),
    'disturbance': ('external velocity disturbance dV at the TCP on/off', None, False),
    'noise': ('position measurement noise on/off', None, False),
    'quantisation': ('encoder quantisation of the reported position on/off', None, False),
    'velocity_filter': ('reported velocity = low-pass finite difference of the reported '
                        'position (off: exact motor-side velocity)', None, False),
    'pose_tracking': ('task-space figures follow the arm as it moves (off: fixed at the '
                      'start pose)', None, False),
    'friction_coulomb_nm': ('Coulomb friction per joint, N m (6 values)', (0.0, 1e4), False),
    'friction_static_nm': ('static (breakaway) friction per joint, N m (6 values)',
                           (0.0, 1e4), False),
    'friction_stribeck_rad_s': ('Stribeck velocity, rad/s', (1e-4, 10.0), False),
    'friction_viscous_nms': ('extra viscous friction per joint, N m s/rad (6 values)',
                             (0.0, 1e4), False),
    'cogging_nm': ('motor cogging amplitude per joint (periodic in pole pairs x motor angle),'
                   ' N m at the joint (6 values)', (0.0, 1e3), False),
    'gear_ripple_nm': ('reducer input-stage torque ripple per joint, N m at the joint '
                       '(6 values)', (0.0, 1e3), False),
    'gear_ripple_per_motor_rev': ('periods of the reducer ripple per motor turn', (1, 100),
                                  False),
    'disturbance_amplitude_m_s': ('amplitude of the velocity disturbance dV per axis, m/s',
                                  (0.0, 1.0), False),
    'disturbance_frequency_hz': ('frequency of dV, Hz', (0.0, 100.0), False),
    'noise_position_m': ('std of the position noise per axis, m', (0.0, 1e-2), False),
    'quantisation_m': ('position quantum, m', (0.0, 1e-2), False),
    'velocity_filter_hz': ('cut-off of the velocity low-pass, Hz', (0.1, 1000.0), False),
    'max_speed': ('largest accepted command jump per period / T, m/s', (1e-4, 10.0), False),
    'workspace_min': ('workspace box lower corner x, y, z in base_link, m', (-3.0, 3.0), False),
    'workspace_max': ('workspace box upper corner x, y, z in base_link, m', (-3.0, 3.0), False),
    'joint_limit_margin_rad': ('margin inside the joint limits for commands, rad', (0.0, 0.5),
                               False),
    'min_sigma': ('smallest accepted singular value of the 6x6 Jacobian', (0.0, 1.0), False),
    'quaternion_tolerance': ('accepted | |q| - 1 | of the command orientation', (1e-9, 0.5),
                             False),
    'max_command_age_s': ('real time: oldest accepted command stamp, s', (1e-3, 100.0), False),
    'frame_id': ('required frame of commands and frame of outputs', None, True),
    'fault_reaction': ("'reject': drop a bad sample and hold; 'fault': also latch a fault "
                       '(hold position until ~/reset)', ('reject', 'fault'), False),
    'lockstep': ('lockstep with the clients (publishes /clock) instead of real time', None,
                 True),
    'seed': ('seed of the random generator (noise)', (0, 2 ** 31 - 1), True),
    'kinematics_update_steps': ('steps between IK/Jacobian refreshes', (1, 10000), True),
    'dynamics_update_steps': ('steps between pose-tracking rebuilds of the dynamics',
                              (1, 100000), True),
    'rt_priority': ('real time: SCHED_FIFO priority of the periodic thread (0: normal '
                    'scheduling; needs CAP_SYS_NICE, otherwise a warning and normal '
                    'scheduling)', (0, 99), True),
    'lockstep_timeout_s': ('lockstep: wall time to wait for a command before holding, s',
                           (1e-3, 3600.0), False),
    'command_timeout_s': ('real time: watchdog on the command stream, s', (1e-3, 3600.0),
                          False),
}
EXTRA_DEFAULTS = {'lockstep_timeout_s': 1.0, 'command_timeout_s': 0.1, 'rt_priority': 0}
ARRAY_LEN = {'friction_coulomb_nm': 6, 'friction_static_nm': 6, 'friction_viscous_nms': 6,
             'cogging_nm': 6, 'gear_ripple_nm': 6, 'workspace_min': 3, 'workspace_max': 3}


class _OwnThread(CallbackGroup):
    """Entities the executor must leave alone: the lockstep thread waits on them itself."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def _stamp(ns: int) -> TimeMsg:
    return TimeMsg(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


class RobotEmulatorNode(Node):

    def __init__(self):
        super().__init__('robot_emulator')
        self._declare_parameters()
        self.cfg = self._config_from_params()
        self.lockstep = self.cfg.lockstep
        self.lockstep_timeout_s = self.get_parameter('lockstep_timeout_s').value
        self.command_timeout_s = self.get_parameter('command_timeout_s').value
        start_ns = 0 if self.lockstep else time.time_ns()
        self.emu = Emulator(self.cfg, poses=load_poses(), start_ns=start_ns)
        self.lock = threading.RLock()
        self.logs = RateLimiter(1.0)
        self.diag_limiter = RateLimiter(0.2)
        self.started = False
        self.timeouts = 0
        self.watchdog_active = False
        self.missed = 0
        self.periods = 0
        self.lateness_max_us = 0.0
        self.lateness_hist = np.zeros(LATENESS_BINS, np.int64)  # whole run, 10 us bins
        self.compute_us: deque = deque(maxlen=5000)
        self.last_cmd_wall = None
        # the /diagnostics status name: 'robot_emulator', in a namespace 'arm1/robot_emulator'
        self.status_name = f'{self.get_namespace().strip("/")}/{self.get_name()}'.lstrip('/')

        # No default QoS-event handlers: each would add a waitable to every executor wait,
        # which costs more than the whole emulator step.
        pub = lambda t, n: self.create_publisher(  # noqa: E731
            t, n, PUB_QOS, event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        # relative to the namespace (-r __ns:=/arm1 moves the cell); /diagnostics, /clock global
        self.pub_pose = pub(PoseStamped, 'robot/pose')
        self.pub_vel = pub(TwistStamped, 'robot/velocity')
        self.pub_js = pub(JointState, 'robot/joint_states')
        self.pub_diag = pub(DiagnosticArray, '/diagnostics')
        self.pub_clock = pub(Clock, '/clock') if self.lockstep else None
        # The stepping thread takes the commands from the subscription itself (lockstep: it
        # waits on it; real time: it drains it at each tick). The executor never touches it:
        # its per-wait bookkeeping would dominate the lockstep round trip, and in real time
        # it would hold the GIL against the periodic thread at every command.
        self.cmd_sub = self.create_subscription(
            PoseStamped, 'robot/pose_command', self._on_command, QOS,
            callback_group=_OwnThread(),
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._msgs()
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"robot_emulator: pose '{self.emu.pose['name']}', preset '{self.cfg.preset}', "
            f'{self.cfg.rate_hz:g} Hz, delay {self.cfg.delay_s * 1e3:g} ms, '
            f"{'lockstep' if self.lockstep else 'real time'}, effects "
            f'{[e for e in EFFECTS if getattr(self.cfg, e)]}')
        self._stop = threading.Event()
        if self.lockstep:
            self.last_publish_wall = time.monotonic()
            self._publish_outputs(self.emu.outputs())
            target = self._lockstep_loop
        else:
            target = self._realtime_loop
        self._thread = threading.Thread(target=target, daemon=True)
        self._thread.start()

    # ---- parameters ---------------------------------------------------------------------
    def _declare_parameters(self) -> None:
        preset_desc = self._descriptor('preset', PT.PARAMETER_STRING)
        preset = self.declare_parameter('preset', 'realistic', preset_desc).value
        defaults = PRESETS.get(preset, PRESETS['realistic'])
        for name, (desc, rng, ro) in PARAMS.items():
            if name == 'preset':
                continue
            default = EXTRA_DEFAULTS.get(name, getattr(_D, name, None))
            if name in defaults:
                default = defaults[name]
            if isinstance(default, bool):
                ptype = PT.PARAMETER_BOOL
            elif isinstance(default, int):
                ptype = PT.PARAMETER_INTEGER
            elif isinstance(default, float):
                ptype = PT.PARAMETER_DOUBLE
            elif isinstance(default, str):
                ptype = PT.PARAMETER_STRING
            else:
                ptype = PT.PARAMETER_DOUBLE_ARRAY
                default = [float(v) for v in default]
            self.declare_parameter(name, default, self._descriptor(name, ptype))
        if preset not in PRESETS:
            raise SystemExit(f"invalid preset '{preset}': allowed {sorted(PRESETS)}")
        bad = [self._check(n, self.get_parameter(n).value) for n in (*PARAMS, 'use_sim_time')]
        bad = [b for b in bad if b]
        if bad:
            raise SystemExit('invalid parameters: ' + '; '.join(bad))

    def _descriptor(self, name, ptype) -> ParameterDescriptor:
        desc, rng, ro = PARAMS[name]
        d = ParameterDescriptor(name=name, type=ptype, read_only=ro)
        if name == 'pose':  # '-p pose:=2' arrives as an integer, 'pose:=front_low' as text
            d.dynamic_typing = True
        text = desc
        if isinstance(rng, tuple) and rng and isinstance(rng[0], str):
            text += f'; one of {list(rng)}'
        elif rng is not None and ptype == PT.PARAMETER_INTEGER:
            d.integer_range = [IntegerRange(from_value=int(rng[0]), to_value=int(rng[1]),
                                            step=0)]
        elif rng is not None and ptype == PT.PARAMETER_DOUBLE:
            d.floating_point_range = [FloatingPointRange(from_value=float(rng[0]),
                                                         to_value=float(rng[1]), step=0.0)]
        elif rng is not None:
            text += f'; each in [{rng[0]:g}, {rng[1]:g}]'
        if ro:
            text += ' (read-only: set at start)'
        d.description = text
        return d

    def _check(self, name, value) -> str | None:
        """Why ``value`` is not allowed for ``name`` (None when it is)."""
        if name == 'use_sim_time':
            return (None if value is False else
                    f'use_sim_time = {value} is not allowed: robot_emulator owns the clock '
                    '(lockstep publishes /clock, real time runs on the wall clock); only false')
        if name not in PARAMS:
            return None
        _, rng, _ = PARAMS[name]
        if name == 'pose':
            try:
                from .emulator import resolve_pose
                resolve_pose(load_poses(), str(value))
            except ValueError as exc:
                return str(exc)
            return None
        if isinstance(rng, tuple) and rng and isinstance(rng[0], str):
            return None if value in rng else f"{name} = '{value}' is not one of {list(rng)}"
        if rng is None:
            return None
        vals = [value] if isinstance(value, (str, bytes)) or not hasattr(value, '__len__') \
            else list(value)
        shown = '[' + ', '.join(map(_plain, vals)) + ']' if name in ARRAY_LEN else _plain(value)
        if name in ARRAY_LEN and len(vals) != ARRAY_LEN[name]:
            return f'{name} = {shown}: needs {ARRAY_LEN[name]} values, got {len(vals)}'
        for i, v in enumerate(vals):
            if isinstance(v, bool) or not np.isfinite(float(v)) or not rng[0] <= v <= rng[1]:
                which = f' (element {i}: {_plain(v)})' if name in ARRAY_LEN else ''
                return (f'{name} = {shown}{which} is outside the allowed range '
                        f'[{rng[0]:g}, {rng[1]:g}]')
        return None

    def _config_from_params(self) -> Config:
        return Config.from_parameters({name: self.get_parameter(name).value
                                       for name in PARAMS})

    def _on_set_parameters(self, params) -> SetParametersResult:
        changes = {}
        for p in params:
            if p.name in PARAMS and PARAMS[p.name][2]:
                return SetParametersResult(successful=False,
                                           reason=f'{p.name} is read-only: needs a restart')
            why = self._check(p.name, p.value)
            if why:
                return SetParametersResult(successful=False, reason=why)
            if p.name in ('lockstep_timeout_s', 'command_timeout_s', 'rt_priority'):
                continue
            if hasattr(_D, p.name):
                changes[p.name] = (tuple(float(v) for v in p.value) if p.name in ARRAY_LEN
                                   else p.value)
        if not hasattr(self, 'emu'):
            return SetParametersResult(successful=True)
        cfg = self.emu.cfg.replace(**changes)
        if np.any(np.asarray(cfg.workspace_min) >= np.asarray(cfg.workspace_max)):
            return SetParametersResult(successful=False, reason=(
                f'workspace_min {list(cfg.workspace_min)} must be below workspace_max '
                f'{list(cfg.workspace_max)} on every axis'))
        with self.lock:
            try:
                if changes:
                    self.emu.reconfigure(**changes)
            except (ValueError, np.linalg.LinAlgError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            for p in params:
                if p.name == 'lockstep_timeout_s':
                    self.lockstep_timeout_s = p.value
                elif p.name == 'command_timeout_s':
                    self.command_timeout_s = p.value
        return SetParametersResult(successful=True)

    # ---- messages -----------------------------------------------------------------------
    def _msgs(self) -> None:
        frame = self.cfg.frame_id
        self.m_pose = PoseStamped()
        self.m_pose.header.frame_id = frame
        self.m_vel = TwistStamped()
        self.m_vel.header.frame_id = frame
        self.m_js = JointState()
        self.m_js.header.frame_id = frame
        self.m_js.name = list(JOINT_NAMES)
        self.m_clock = Clock()

    def _publish_outputs(self, o) -> None:
        st = _stamp(o.stamp_ns)
        if self.pub_clock is not None:
            self.m_clock.clock = st
            self.pub_clock.publish(self.m_clock)
        m = self.m_pose
        m.header.stamp = st
        p = o.position
        m.pose.position.x, m.pose.position.y, m.pose.position.z = float(p[0]), float(p[1]), \
            float(p[2])
        q = o.orientation
        (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
         m.pose.orientation.w) = float(q[0]), float(q[1]), float(q[2]), float(q[3])
        self.pub_pose.publish(m)
        v = self.m_vel
        v.header.stamp = st
        vv = o.velocity
        v.twist.linear.x, v.twist.linear.y, v.twist.linear.z = float(vv[0]), float(vv[1]), \
            float(vv[2])
        self.pub_vel.publish(v)
        js = self.m_js
        js.header.stamp = st
        js.position = o.joint_positions.tolist()
        js.velocity = o.joint_velocities.tolist()
        self.pub_js.publish(js)

    @staticmethod
    def _command(msg: PoseStamped) -> Command:
        p, q = msg.pose.position, msg.pose.orientation
        return Command(msg.header.frame_id,
                       msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                       np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w]))

    def _report(self, code: str, message: str) -> None:
        now = time.monotonic()
        if self.logs.allow(code, now):
            n = self.logs.suppressed.pop(code, 0)
            more = f' ({n} more since the last line)' if n else ''
            self.get_logger().warning(f'[{code}] {message}{more}')
        if self.diag_limiter.allow('diag', now):
            self._publish_diagnostics()

    # ---- lockstep -----------------------------------------------------------------------
    def _on_command(self, msg: PoseStamped) -> None:
        try:
            cmd = self._command(msg)
        except Exception as exc:  # noqa: BLE001 - a malformed message must not kill us
            self._report('malformed', f'cannot read command: {exc}')
            return
        self.last_cmd_wall = time.monotonic()
        with self.lock:
            t0 = time.perf_counter()
            v = self.emu.submit(cmd)
            if not v.answers_step:
                self._report(v.code, v.message)
                return
            out = self.emu.advance(cmd.position if v.ok else None, defer_housekeeping=True)
            self.compute_us.append((time.perf_counter() - t0) * 1e6)
            self.started = True
            self._publish_outputs(out)
            self.last_publish_wall = time.monotonic()
            self.emu.housekeeping()  # while the clients work on their answer
        if not v.ok:
            self._report(v.code, v.message)

    def _lockstep_loop(self) -> None:
        ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, self.context.handle)
        handle = self.cmd_sub.handle
        while not self._stop.is_set() and self.context.ok():
            if self.started:
                wait = self.last_publish_wall + self.lockstep_timeout_s - time.monotonic()
            else:
                wait = self.last_publish_wall + RESTING_REPUBLISH_S - time.monotonic()
            wait = min(max(wait, 0.0), 0.05)
            ws.clear_entities()
            ws.add_subscription(handle)
            try:
                ws.wait(int(wait * 1e9))
                ready = ws.get_ready_entities('subscription')
                while ready:
                    info = handle.take_message(PoseStamped, False)
                    if info is None:
                        break
                    self._on_command(info[0])
                self._lockstep_timer()
            except Exception as exc:  # noqa: BLE001 - shutting down, or a bug: say which
                if self._stop.is_set() or not self.context.ok():
                    return
                self.get_logger().error(f'lockstep loop: {type(exc).__name__}: {exc}')

    def _lockstep_timer(self) -> None:
        now = time.monotonic()
        with self.lock:
            if not self.started:
                if now - self.last_publish_wall >= RESTING_REPUBLISH_S:
                    self._publish_outputs(self.emu.outputs())
                    self.last_publish_wall = now
                return
            if now - self.last_publish_wall < self.lockstep_timeout_s:
                return
            self.timeouts += 1
            k = self.emu.k
            msg = (f'no command for step {k} within lockstep_timeout_s '
                   f'{self.lockstep_timeout_s:g} s: holding the last command')
            self.emu.note('lockstep_timeout', msg)
            out = self.emu.advance(None)
            self._publish_outputs(out)
            self.last_publish_wall = time.monotonic()
        self._report('lockstep_timeout', msg)

    # ---- real time ----------------------------------------------------------------------
    def _realtime_loop(self) -> None:
        # the executor thread must hand over the GIL quickly when this thread wakes up
        sys.setswitchinterval(2e-4)
        prio = self.get_parameter('rt_priority').value
        if prio > 0:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))  # this thread
                self.get_logger().info(f'real-time thread at SCHED_FIFO priority {prio}')
            except (OSError, AttributeError) as exc:
                self.get_logger().warning(f'rt_priority {prio} not applied ({exc}): normal '
                                          'scheduling')
        handle = self.cmd_sub.handle
        T = self.emu.T
        t0 = time.monotonic()
        with self.lock:
            self._publish_outputs(self.emu.outputs())
        k = 0  # == self.emu.k: step k is due at t0 + k T
        while not self._stop.is_set() and rclpy.ok(context=self.context):
            k += 1
            deadline = t0 + k * T
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            late = time.monotonic() - deadline
            late_us = late * 1e6
            self.lateness_hist[min(int(late_us // LATENESS_BIN_US), LATENESS_BINS - 1)] += 1
            self.periods += 1
            if late_us > self.lateness_max_us:
                self.lateness_max_us = late_us
            try:
                self._realtime_period(handle, late, T)
            except Exception as exc:  # noqa: BLE001 - shutting down, or a bug: say which
                if self._stop.is_set() or not self.context.ok():
                    return
                self.get_logger().error(f'real-time loop: {type(exc).__name__}: {exc}')
            k = self.emu.k

    def _realtime_period(self, handle, late: float, T: float) -> None:
        tc = time.perf_counter()
        with self.lock:
            missed = int(late // T) if late > T else 0
            for _ in range(missed):  # keep simulated time on the wall clock
                self.emu.advance(None)
            self.missed += missed
            position, msgs = None, []
            while True:
                info = handle.take_message(PoseStamped, False)
                if info is None:
                    break
                try:
                    cmd = self._command(info[0])
                except Exception as exc:  # noqa: BLE001 - never let a message kill us
                    msgs.append(('malformed', f'cannot read command: {exc}'))
                    continue
                self.last_cmd_wall = time.monotonic()
                v = self.emu.submit(cmd)
                if v.ok:
                    position = cmd.position
                else:
                    msgs.append((v.code, v.message))
            self._watchdog()
            out = self.emu.advance(position, defer_housekeeping=True)
            self.compute_us.append((time.perf_counter() - tc) * 1e6)
            self._publish_outputs(out)
            self.emu.housekeeping()
        for code, m in msgs:
            self._report(code, m)

    def _watchdog(self) -> None:
        if self.last_cmd_wall is None:
            return
        silent = time.monotonic() - self.last_cmd_wall
        if silent > self.command_timeout_s and not self.watchdog_active:
            self.watchdog_active = True
            msg = (f'command stream stopped: nothing for {silent:.3f} s > command_timeout_s '
                   f'{self.command_timeout_s:g} s: holding position')
            self.emu.note('watchdog', msg)
            self._report('watchdog', msg)
        elif silent <= self.command_timeout_s and self.watchdog_active:
            self.watchdog_active = False
            self.get_logger().info('command stream resumed')

    # ---- service and diagnostics ----------------------------------------------------------
    def _on_reset(self, request, response):
        with self.lock:
            was = self.emu.reset_fault()
        response.success = True
        response.message = f'fault cleared ({was})'
        self.get_logger().info(response.message)
        self._publish_diagnostics()
        return response

    def _publish_diagnostics(self) -> None:
        with self.lock:
            st = self.emu.status
            stamp_ns = self.emu.stamp_ns
            kv = {
                'mode': 'lockstep' if self.lockstep else 'real time',
                'step': str(self.emu.k),
                'sim_time_s': f'{stamp_ns * 1e-9:.6f}',
                'pose': self.emu.pose['name'], 'preset': self.cfg.preset,
                'fault': st.fault or 'none',
                'last_rejection': f'{st.last_code}: {st.last_message}' if st.last_code else 'none',
                'held_at_limit': (f'{st.limit_code}: {st.limit_message}' if st.limit_code
                                  else 'none'),
                'lockstep_timeouts': str(self.timeouts),
                'watchdog': 'holding' if self.watchdog_active else 'ok',
                'missed_periods': str(self.missed),
                'periods': str(self.periods),
                'period_lateness_us_max_all': f'{self.lateness_max_us:.1f}',
                'dynamics_rebuilds': str(st.rebuilds),
            }
            for code, n in sorted(st.counts.items()):
                kv[f'count_{code}'] = str(n)
            compute = list(self.compute_us)
            hist = self.lateness_hist.copy()
            fault, last_code, summary = st.fault, st.last_code, st.rejection_summary()
        # statistics outside the lock (the real-time thread must not wait for them)
        if compute:
            a = np.array(compute)
            kv['compute_us_p50'] = f'{np.percentile(a, 50):.1f}'
            kv['compute_us_p99'] = f'{np.percentile(a, 99):.1f}'
            kv['compute_us_max'] = f'{a.max():.1f}'
        if hist.sum():
            c = np.cumsum(hist) / hist.sum()
            for q in (50, 99):
                kv[f'period_lateness_us_p{q}'] = (
                    f'{(np.searchsorted(c, q / 100) + 1) * LATENESS_BIN_US:.0f}')
        if fault:
            level, message = DiagnosticStatus.ERROR, f'FAULT: {fault}'
        elif self.watchdog_active:
            level, message = DiagnosticStatus.WARN, 'command stream stopped: holding'
        elif last_code:
            level = DiagnosticStatus.WARN
            message = summary
        else:
            level, message = DiagnosticStatus.OK, 'running'
        arr = DiagnosticArray()
        arr.header.stamp = _stamp(stamp_ns)
        arr.status = [DiagnosticStatus(level=level, name=self.status_name, message=message,
                                       hardware_id='emulated racer7_like',
                                       values=[KeyValue(key=k, value=v) for k, v in kv.items()])]
        self.pub_diag.publish(arr)

    def shutdown(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)

    close = shutdown     # what entry.run_node calls on the way out


def _plain(value) -> str:
    """Format a parameter value as a user writes it (no Python reprs such as array('d', ...))."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:g}'
    return str(value)


_UNIT_SUFFIX = re.compile(r'^(.*), (Hz|s|kg|N s/m|N/m|N m s/rad|N m|rad/s|m/s|m|rad)'
                          r'( at the joint)?( \(\d values\))?$')
"""The descriptions of `PARAMS` end in ``, <unit>`` (what ``ros2 param describe`` shows);
--help writes the unit apart, as the other nodes do."""
_UNITS = {'kp': 'N s/m', 'ki': 'N/m'}


def parameter_rows():
    """``(name, default, unit, description, allowed, read_only)`` of every parameter (--help)."""
    from dob_control.nodes.entry import allowed_range
    rows = []
    for name, (text, rng, read_only) in PARAMS.items():
        default = EXTRA_DEFAULTS.get(name, getattr(_D, name, None))
        unit = _UNITS.get(name, '')
        m = _UNIT_SUFFIX.match(text)
        if m:
            unit = m.group(2)
            text = m.group(1) + (' (at the joint)' if m.group(3) else '')
        if isinstance(rng, tuple) and rng and isinstance(rng[0], str):
            allowed = 'one of ' + ', '.join(rng)
        elif isinstance(rng, tuple):
            allowed = allowed_range(*rng, unit)
            if name in ARRAY_LEN:
                allowed += f' each, {ARRAY_LEN[name]} values'
        else:
            allowed = ''
        rows.append((name, default, unit, text, allowed, read_only))
    return rows


def help_description() -> str:
    """--help text: what the node is, then its limits and the reach of each pose."""
    reach = _LIMITS_DOC[_LIMITS_DOC.index('Reach ('):].strip().replace('\n::\n', '')
    return (__doc__.strip().split('\n\n')[0]
            + '\n\nLimits: a command beyond the workspace box, the '
            'joint limits (minus joint_limit_margin_rad) or min_sigma is refused, except one '
            'that backs out (no worse than where the robot is); see '
            'robot_emulator/kinematic_limits.py.\n\n' + reach)


def main(args=None) -> int:
    from dob_control.nodes.entry import run_node
    return run_node(RobotEmulatorNode, 'robot_emulator', help_description(),
                    parameter_rows(), args)


if __name__ == '__main__':
    main()
