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
whose outputs were published last. By default (``lockstep_timeout_s`` 0) the emulator waits
for it however long it takes: simulated time stands still meanwhile, so a loaded machine
changes nothing but the pace; after a second of waiting the step's outputs go out again,
same stamp, once a second (a client started or restarted meanwhile answers them). With
``lockstep_timeout_s`` > 0, if none comes within that much wall time (what has arrived is
taken first: the emulator's own slow moment is not a missing answer), the last command is
held (``Vi = 0``), the step advances, and the hold is
logged and counted in ``/diagnostics`` (``lockstep_timeouts``, published at once). A
command with a stamp older than the current step (or not after the last accepted stamp) is
rejected and does not answer the step. Same parameters and commands give identical outputs
bit for bit (``seed`` seeds the noise).

Both loops run on the node's hot path (`dob_control.ros.hot_path`: a thread of its own
taking the commands from a fixed wait set, under SCHED_FIFO with ``rt_priority`` > 0); its
log lines and /diagnostics reports are handed to the executor, which keeps the parameter
services, ``~/reset`` and the 1 Hz status. ``robot/joint_states`` goes out with every
``joint_states_decimation``-th step and ``/clock`` with every step, each only while someone
subscribes; pose and velocity always.

Real time (default): a dedicated thread wakes at absolute deadlines ``t_0 + k T``
(monotonic clock), takes every command received since the previous period (each is
validated; the latest valid one is applied; none: hold), advances and publishes; a
wake-up later than one period counts missed periods
(they are stepped holding the command, so simulated time stays on the wall clock). If no
command arrives for ``command_timeout_s`` after the stream started, the watchdog holds
position and reports on ``/diagnostics`` until commands resume.

Bad input: see ``robot_emulator.safety`` (codes, reactions ``reject``/``fault``); each
rejection is logged (at most once per second per code, with a count of suppressed lines) and
counted on ``/diagnostics``. Parameters: the rows of ``robot_emulator.parameters.TABLE``,
each declared with a descriptor (description with unit, range, read-only when a restart is
needed); a set is validated in ``on_set`` (refused with a reason naming the value and the
allowed range) and applied in ``post_set``: figures changed at run time rebuild the
discretisation keeping the state; each accepted set is logged as one line, ``parameters
changed (name: old -> new, ...)``. ``velocity_filter_hz`` and ``disturbance_frequency_hz``
must lie below the Nyquist rate ``rate_hz / 2``, at start and live (the filter is discretised
and the disturbance sampled at the steps). ``linear_model_x/y/z`` are reported, not
settable: the node sets them at start to the emulator's two-mass figures there.

The loops' rules (latest valid command of the period, missed-period catch-up, watchdog,
lockstep hold) are ``robot_emulator.loop_policy``; the /diagnostics keys and timing
statistics ``robot_emulator.loop_status``.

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

/diagnostics level: ERROR while a fault is latched; WARN while the watchdog holds or when the
latest refusal (or lockstep hold, or watchdog stop) was noted at most
``loop_status.RECENT_REJECTION_S`` (2 s) of robot time (the steps' stamps) before the status's
step; else OK ``running``. When the latest refusal leaves that window a status goes out at
that step (not only at the next 1 Hz one), and ``~/reset`` ends it at once: refusals before
the reset no longer count (their counts stay).

/diagnostics keys: mode, step, sim_time_s, pose, preset, fault, last_rejection,
last_rejection_sim_time_s (the stamp of the step it was noted at; none after ``~/reset``),
held_at_limit
(the last workspace / joint_limits / singularity refusal, until a command inside every limit is
accepted), lockstep_timeouts, watchdog, missed_periods, periods,
period_lateness_us_p50/_p99/_p99_9 (whole run, 10 us bins), period_lateness_us_max_all,
compute_us_p50/_p99/_p99_9/_max (last 5000 steps), dynamics_rebuilds,
command_deadline_met/_missed and command_round_trip_us_p50/_p99/_p99_9/_max
(``loop_status.CommandDeadlines``), count_<code> per rejection code (the whole run). A WARN
status's message names the last rejection's code, reason and age, and the limit the robot is
held at when that rejection is another (at a limit, a client that moves on is refused for
'speed': a jump from the held command).
"""
from __future__ import annotations

import threading
import time

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from dob_control.common.parameter_table import ParameterError, change_text
from dob_control.common.robot_fault import ERROR, OK, WARN
from dob_control.ros import cdr
from dob_control.ros.hot_path import STOP_POLL_S, Handoff, HotPath
from dob_control.ros.parameters import Binding, declare, descriptor

from .arm_model import JOINT_NAMES
from .emulator import Emulator
from .kinematic_limits import __doc__ as _LIMITS_DOC
from .loop_policy import RealTimeLoop, Unreadable, hold_step
from .loop_status import (LoopHealth, rejection_age_s, rejection_recent, status_level,
                          status_values, timing_values)
from .parameters import (EFFECTS, FIGURES_TABLE, TABLE, Config, preset_defaults,
                         reported_linear_model, reported_problem, sim_time_problem)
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
WAITING_REPUBLISH_S = 1.0
"""Lockstep, waiting for an answer: the current step's outputs are published again this often
(wall, s), so that a client started (or restarted) meanwhile sees a step to answer."""
LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN,
          'ERROR': DiagnosticStatus.ERROR}


def _stamp(ns: int) -> TimeMsg:
    return TimeMsg(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def _refuse(why: str | None) -> None:
    """End the start-up with one line (``run_node``: 'robot_emulator: error: ...', exit 2)."""
    if why:
        raise SystemExit(f'invalid parameters: {why}')


class RobotEmulatorNode(Node):

    def __init__(self):
        super().__init__('robot_emulator')
        self.cfg = self._declare_parameters()
        self.lockstep = self.cfg.lockstep
        self.emu = Emulator(self.cfg)          # real time: restart_clock when the loop starts
        self._declare_reported()
        self.rt = RealTimeLoop(self.emu)
        self.health = LoopHealth()
        self.lock = threading.RLock()
        self.logs = RateLimiter(1.0)
        self.diag_limiter = RateLimiter(0.2)
        self._warned = False    # the last /diagnostics was WARN for a recent refusal
        self.started = False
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
        # The stepping thread (the hot path) takes the commands from the subscription itself
        # (lockstep: it waits on it; real time: it drains it at each tick); the executor
        # never touches it: its per-wait bookkeeping would dominate the lockstep round trip,
        # and in real time it would hold the GIL against the periodic thread at every
        # command. Logging and /diagnostics go to the executor through the hand-off.
        self.hot = HotPath(self, 'robot_emulator hot path')
        self.handoff = Handoff(self)
        self.cmd_sub = self.hot.subscription(PoseStamped, 'robot/pose_command', QOS,
                                             self._on_command, raw=True)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.binding = Binding(self, TABLE, self._apply, extra_checks=self._sim_time)
        self._msgs()
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"robot_emulator: pose '{self.emu.pose.name}', preset '{self.cfg.preset}', "
            f'{self.cfg.rate_hz:g} Hz, delay {self.cfg.delay_s * 1e3:g} ms, '
            f"{'lockstep' if self.lockstep else 'real time'}, effects "
            f'{[e for e in EFFECTS if getattr(self.cfg, e)]}')
        if self.lockstep:
            self.last_publish_wall = time.monotonic()
            self._republished_wall = self.last_publish_wall
            self._publish_outputs(self.emu.outputs())
        self.hot.start(self._lockstep_loop if self.lockstep else self._realtime_loop,
                       priority=self.cfg.rt_priority, report=self.handoff.log_priority)

    # ---- parameters ---------------------------------------------------------------------
    def _declare_parameters(self) -> Config:
        """Declare the figures (the preset first: it sets the defaults), check them at start."""
        p = TABLE['preset']
        preset = self.declare_parameter(p.name, p.default_value, descriptor(p)).value
        self._defaults = preset_defaults(preset)
        values = declare(self, FIGURES_TABLE, self._defaults)
        _refuse(sim_time_problem(self.get_parameter('use_sim_time').value))
        try:
            return Config.from_parameters(FIGURES_TABLE.validate(values, self._defaults))
        except ParameterError as err:
            _refuse(str(err))

    def _declare_reported(self) -> None:
        """Declare ``linear_model_*`` with the emulator's figures; refuse other given values."""
        reported = reported_linear_model(self.emu.linear_axis_figures())
        values = declare(self, TABLE, {**self._defaults, **reported})
        _refuse(reported_problem(values, reported))

    def _sim_time(self, params) -> str | None:
        for p in params:
            if p.name == 'use_sim_time':
                return sim_time_problem(p.value)
        return None

    def _apply(self, accepted: dict, changed: dict) -> None:
        """
        Post-set: apply an accepted set's changed figures to the emulator, under the lock.

        Logs one line per set, ``parameters changed (name: old -> new, ...)``, naming the
        values that differ (none: no line).
        """
        changes = {name: tuple(accepted[name]) if isinstance(accepted[name], list)
                   else accepted[name] for name in changed}
        if not changes:
            return
        with self.lock:
            old = {name: getattr(self.emu.cfg, name) for name in changes}
            try:
                self.emu.reconfigure(**changes)
            except (ValueError, np.linalg.LinAlgError) as exc:  # validated: should not happen
                self.get_logger().error(f'parameters {sorted(changes)} not applied: {exc}')
                return
        text = change_text(old, changes)
        if text:
            self.get_logger().info(f'parameters changed ({text}); effective at the next step')

    # ---- messages -----------------------------------------------------------------------
    def _msgs(self) -> None:
        frame = self.cfg.frame_id
        # pose and velocity as CDR bytes (`cdr`: 1 us each instead of about 25 us in rclpy)
        self.m_pose = cdr.StampedLayout(frame, cdr.POSE)
        self.m_vel = cdr.StampedLayout(frame, cdr.TWIST)
        self.m_js = JointState()
        self.m_js.header.frame_id = frame
        self.m_js.name = list(JOINT_NAMES)
        self.m_clock = Clock()

    def _publish_outputs(self, o) -> None:
        """Publish the outputs of a step: pose and velocity always, the rest when wanted."""
        self.health.deadlines.published(o.stamp_ns, time.time_ns())
        if self.pub_clock is not None and self.pub_clock.get_subscription_count():
            self.m_clock.clock = _stamp(o.stamp_ns)
            self.pub_clock.publish(self.m_clock)
        self.pub_pose.publish(self.m_pose.encode(o.stamp_ns, (*o.position, *o.orientation)))
        v = o.velocity
        self.pub_vel.publish(self.m_vel.encode(o.stamp_ns, (v[0], v[1], v[2], 0.0, 0.0, 0.0)))
        n = self.emu.cfg.joint_states_decimation
        if n and o.step % n == 0 and self.pub_js.get_subscription_count():
            js = self.m_js
            js.header.stamp = _stamp(o.stamp_ns)
            js.position = o.joint_positions.tolist()
            js.velocity = o.joint_velocities.tolist()
            self.pub_js.publish(js)
        if self._warned and not rejection_recent(self.emu.status, o.stamp_ns):
            # the refusal the last status warned of is no longer recent: say OK now, not at
            # the next 1 Hz status (in robot time, the step at which it ended)
            self._warned = False
            self.handoff.post(self._publish_diagnostics)

    @staticmethod
    def _command(data: bytes) -> Command:
        """Read a pose command's CDR bytes (ValueError: not a PoseStamped)."""
        frame, stamp_ns, pose = cdr.decode(data, cdr.POSE)
        return Command(frame, stamp_ns, np.array(pose[:3]), np.array(pose[3:]))

    def _report(self, code: str, message: str) -> None:
        """From the hot path: log (once a second per code) and report, on the executor."""
        now = time.monotonic()
        if self.logs.allow(code, now):
            n = self.logs.suppressed.pop(code, 0)
            more = f' ({n} more since the last line)' if n else ''
            self.handoff.log(WARN, f'[{code}] {message}{more}')
        if self.diag_limiter.allow('diag', now):
            self.handoff.post(self._publish_diagnostics)

    # ---- lockstep -----------------------------------------------------------------------
    def _on_command(self, msg: bytes, info: dict) -> None:
        try:
            cmd = self._command(msg)
        except Exception as exc:  # noqa: BLE001 - a malformed message must not kill us
            self._report('malformed', f'cannot read command: {exc}')
            return
        with self.lock:
            self.health.deadlines.received(cmd.stamp_ns, info.get('received_timestamp', 0))
            t0 = time.perf_counter()
            v = self.emu.submit(cmd)
            if not v.answers_step:
                self._report(v.code, v.message)
                return
            out = self.emu.advance(cmd.position if v.ok else None, defer_housekeeping=True)
            self.health.compute.add((time.perf_counter() - t0) * 1e6)
            if not self.started:        # the run starts: say 'mode: lockstep' at once
                self.handoff.post(self._publish_diagnostics)
            self.started = True
            self._publish_outputs(out)
            self.last_publish_wall = time.monotonic()
            self.emu.housekeeping()  # while the clients work on their answer
        if not v.ok:
            self._report(v.code, v.message)

    def _lockstep_loop(self) -> None:
        hot = self.hot
        while not hot.stopping:
            timeout = self.emu.cfg.lockstep_timeout_s
            if not self.started:
                wait = self.last_publish_wall + RESTING_REPUBLISH_S - time.monotonic()
            elif timeout > 0:
                wait = self.last_publish_wall + timeout - time.monotonic()
            else:
                wait = STOP_POLL_S      # no time-out: wait for the answer
            try:
                hot.take_ready(hot.wait(wait))
                self._lockstep_timer()
            except Exception as exc:  # noqa: BLE001 - shutting down, or a bug: say which
                if hot.stopping:
                    return
                self.handoff.log(ERROR, f'lockstep loop: {type(exc).__name__}: {exc}')

    def _lockstep_timer(self) -> None:
        now = time.monotonic()
        with self.lock:
            if not self.started:
                if now - self.last_publish_wall >= RESTING_REPUBLISH_S:
                    self._publish_outputs(self.emu.outputs())
                    self.last_publish_wall = now
                return
            timeout = self.emu.cfg.lockstep_timeout_s
            if timeout <= 0 or now - self.last_publish_wall < timeout:
                # still waiting: the step's outputs again, same stamp, once a second (a client
                # that joined or restarted since they went out answers them; one that did
                # answer ignores a repeated stamp)
                last = max(self.last_publish_wall, self._republished_wall)
                if now - last >= WAITING_REPUBLISH_S:
                    self._publish_outputs(self.emu.outputs())
                    self._republished_wall = now
                return
            published = self.last_publish_wall
        # Past the deadline: first take what has arrived, with up to STOP_POLL_S for the
        # middleware's threads to deliver it. This process may itself have been descheduled
        # past the deadline (its wait returned, then it waited for a core or the GIL, its
        # receive threads as well), the answer already sent: that was a slow emulator, not
        # a missing answer.
        self.hot.take_ready(self.hot.wait(STOP_POLL_S))
        with self.lock:
            if self.last_publish_wall != published:
                return                  # answered after all
            out, msg = hold_step(self.emu)
            self._publish_outputs(out)
            self.last_publish_wall = time.monotonic()
        self._report('lockstep_timeout', msg)
        self.handoff.post(self._publish_diagnostics)   # at once: recorders count the holds

    # ---- real time ----------------------------------------------------------------------
    def _realtime_loop(self) -> None:
        T = self.emu.T
        with self.lock:
            # step 0 is stamped now, when the loop starts, not when the node was built (the
            # arm model and the discretisation take about 0.5 s: the stamps ran that far
            # behind the wall clock, and a reference stamped now() took effect that late)
            self.emu.restart_clock(time.time_ns())
            t0 = time.monotonic()
            self._publish_outputs(self.emu.outputs())
        k = 0  # == self.emu.k: step k is due at t0 + k T
        while not self.hot.stopping:
            k += 1
            deadline = t0 + k * T
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            late = time.monotonic() - deadline
            self.health.lateness.add(late * 1e6)
            try:
                self._realtime_period(late)
            except Exception as exc:  # noqa: BLE001 - shutting down, or a bug: say which
                if self.hot.stopping:
                    return
                self.handoff.log(ERROR, f'real-time loop: {type(exc).__name__}: {exc}')
            k = self.emu.k

    def _realtime_period(self, late: float) -> None:
        tc = time.perf_counter()
        stamps = []
        with self.lock:
            due = self.emu.stamp_ns       # the step whose command is due now
            r = self.rt.period(late, self._received(stamps), time.monotonic)
            self.health.compute.add((time.perf_counter() - tc) * 1e6)
            self._publish_outputs(r.outputs)
            self.health.deadlines.period(due, stamps)
            self.emu.housekeeping()
            if r.watchdog and r.watchdog[0] == 'watchdog':
                self._report(*r.watchdog)
            elif r.watchdog:
                self.handoff.log(OK, r.watchdog[1])
        for code, m in r.refused:
            self._report(code, m)

    def _received(self, stamps: list):
        """
        Yield the commands received since the last period (`Unreadable` for a bad one).

        Each command's stamp goes into `stamps`, and its round trip into the deadlines.
        """
        for msg, info in self.hot.take(0):
            try:
                cmd = self._command(msg)
            except Exception as exc:  # noqa: BLE001 - never let a message kill us
                cmd = Unreadable(str(exc))
            else:
                stamps.append(cmd.stamp_ns)
                self.health.deadlines.received(cmd.stamp_ns, info.get('received_timestamp', 0))
            yield cmd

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
            holding = self.rt.watchdog.holding
            kv = status_values(self.emu, lockstep=self.lockstep, watchdog_holding=holding,
                               missed=self.rt.missed, health=self.health)
            compute, lateness = self.health.compute.copy(), self.health.lateness.copy()
            round_trip = self.health.deadlines.round_trip_us.copy()
            st = self.emu.status
            stamp_ns = self.emu.stamp_ns
            age = rejection_age_s(st, stamp_ns)
            recent = rejection_recent(st, stamp_ns)
            level, message = status_level(st.fault, holding, st.last_code if recent else None,
                                          st.rejection_summary(age))
            self._warned = recent   # the hot path posts again when it is no longer recent
        # statistics outside the lock (the real-time thread must not wait for them)
        kv.update(timing_values(compute, lateness, round_trip))
        arr = DiagnosticArray()
        arr.header.stamp = _stamp(stamp_ns)
        arr.status = [DiagnosticStatus(level=LEVELS[level], name=self.status_name,
                                       message=message, hardware_id='emulated racer7_like',
                                       values=[KeyValue(key=k, value=v) for k, v in kv.items()])]
        self.pub_diag.publish(arr)

    def shutdown(self) -> None:
        self.hot.stop()

    close = shutdown     # what entry.run_node calls on the way out


def help_description() -> str:
    """--help text: what the node is, then its limits and the reach of each pose."""
    reach = _LIMITS_DOC[_LIMITS_DOC.index('Reach ('):].strip().replace('\n::\n', '')
    return (__doc__.strip().split('\n\n')[0]
            + '\n\nLimits: a command beyond the workspace box, the '
            'joint limits (minus joint_limit_margin_rad) or min_sigma is refused, except one '
            'that backs out (no worse than where the robot is); see '
            'robot_emulator/kinematic_limits.py.\n\n' + reach)


def main(args=None) -> int:
    from dob_control.ros.entry import run_node
    return run_node(RobotEmulatorNode, 'robot_emulator', help_description(),
                    TABLE, args)


if __name__ == '__main__':
    main()
