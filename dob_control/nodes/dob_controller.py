"""
`dob_controller`: the DOB of docs/reference.md §2 around the robot's Cartesian position interface.

A thin rclpy shell: parameters and their validation live in `dob_control.controller_params`,
the per-sample logic (stamps, references, DOB, pose-command integration, hold, fault) in
`dob_control.command_integrator`. See those modules for the behaviour; this one converts
messages.

Topics
------
Names are relative to the node's namespace (``-r __ns:=/arm1`` moves the whole cell: the
robot's topics become ``/arm1/robot/...``, the controller's ``/arm1/dob_controller/...``); the
node's own signals are private (``~/``); ``/diagnostics`` is global. In the root namespace:
Subscribes ``/robot/velocity`` (TwistStamped, measured TCP velocity), ``/robot/pose``
(PoseStamped; a measurement is answered once the pose of the same stamp has arrived: the
command is bounded against it), ``/dob_controller/reference_velocity`` (TwistStamped ``Vr``;
linear part used; takes effect at its header stamp, 0 = now; a stream silent for
``reference_timeout_s`` ramps to zero) and ``/diagnostics`` (robot faults and status).
Publishes ``/robot/pose_command`` (PoseStamped in ``frame_id``, stamp = the measurement it
answers), ``/dob_controller/command_velocity`` (``Vi``), ``/dob_controller/disturbance``
(Vector3Stamped ``d_hat``) and ``/diagnostics`` (status ``dob_controller: loop``, in a
namespace ``arm1/dob_controller: loop``; it reads the robot's status ``robot_emulator`` of
its own namespace; 1 Hz and within 0.2 s of a change of condition: OK ``running``; WARN
naming the first of a HOLD, ``enabled: false``, a stalled axis (the robot not following: its
command would lead the measured position by more than ``max_command_lead_m``), a reference
timeout; ERROR for a robot fault; values: every condition, the robot's own status, state,
model, counters of `CommandIntegrator.counts`, the measurement-to-command latency
p50/p99/max over the last 5000 answers, from the measurement's DDS source timestamp to the
command's publish on the same host clock, ``late_commands`` answered more than one period
after the measurement was sent, and the callback time).

With ``require_reference`` (default true) nothing is commanded before a first reference
message has arrived: in lockstep the run (sim time) starts only when the experiment node
publishes its first reference.
"""
from __future__ import annotations

from dob_control.nodes import entry  # noqa: F401 - SIGINT/SIGTERM handled before the heavy imports

import time  # noqa: I100 - entry comes first on purpose (above)
from collections import deque

import numpy as np

from dob_control.controller_params import PARAMS, PARAMS_BY_NAME, ParamError, plain, validate
from dob_control.command_integrator import CommandIntegrator

NODE_NAME = 'dob_controller'
ROBOT_STATUS = 'robot_emulator'
"""/diagnostics statuses named ``<namespace>/robot_emulator...`` (the robot in this node's own
namespace; ``robot_emulator...`` in the root namespace) are the robot's: ERROR is a fault."""


def status_prefix(namespace: str, name: str) -> str:
    """
    Return the diagnostic status name of node `name` in `namespace`.

    ``'arm1/robot_emulator'`` for ``/arm1``, plain ``'robot_emulator'`` in the root namespace.
    """
    return f"{namespace.strip('/')}/{name}".lstrip('/')


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _make_node():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
    from rcl_interfaces.msg import (FloatingPointRange, ParameterDescriptor,
                                    SetParametersResult)
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy

    class DobController(Node):

        def __init__(self):
            super().__init__(NODE_NAME)
            self._declare()
            try:
                config = validate(self._values())
            except ParamError as err:
                raise SystemExit(f'invalid start-up parameters: {err}')
            self.integrator = CommandIntegrator(config)
            self.frame_id = config.values['frame_id']
            self.add_on_set_parameters_callback(self._on_set_parameters)

            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             history=HistoryPolicy.KEEP_LAST)
            # names relative to the namespace (-r __ns:=/arm1 moves the whole cell), the
            # node's own signals private; /diagnostics global as in the ROS ecosystem
            self.diag_name = status_prefix(self.get_namespace(), self.get_name()) + ': loop'
            self.robot_status = status_prefix(self.get_namespace(), ROBOT_STATUS)
            # writers keep the last 10 s at 500 Hz (5000 samples, never blocking): a reliable
            # reader starved of CPU (a recorder on a busy machine, lagging by seconds of
            # lockstep traffic) still gets every sample; with 500 one lost 27; readers keep 10
            pub_qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                                 history=HistoryPolicy.KEEP_LAST)
            self.pub_cmd = self.create_publisher(PoseStamped, 'robot/pose_command', pub_qos)
            self.pub_vi = self.create_publisher(TwistStamped, '~/command_velocity', pub_qos)
            self.pub_d = self.create_publisher(Vector3Stamped, '~/disturbance', pub_qos)
            self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
            # the measured pose of every sample: the command is bounded against it
            self.create_subscription(PoseStamped, 'robot/pose', self._on_pose, qos)
            self.create_subscription(TwistStamped, 'robot/velocity', self._on_velocity, qos)
            self.create_subscription(TwistStamped, '~/reference_velocity',
                                     self._on_reference, qos)
            self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)

            self._cmd = PoseStamped()
            self._cmd.header.frame_id = self.frame_id
            self._vi = TwistStamped()
            self._vi.header.frame_id = self.frame_id
            self._d = Vector3Stamped()
            self._d.header.frame_id = self.frame_id
            self._unanswered = None          # latest new measurement not answered yet
            self._last_measurement_wall = None
            self._latency_us = deque(maxlen=5000)       # callback entry -> command sent
            self._m2c_us = deque(maxlen=5000)           # measurement sent -> command sent
            self._late = 0
            self._stamp_steps = deque(maxlen=500)
            self._last_stamp = None
            self._fault_reason = ''
            self._robot_status = ''             # the robot's last non-OK status message
            self._conditions = []               # CommandIntegrator.conditions() last answer
            self._last_event_diag = -1e9
            self._events = deque(maxlen=20)
            self._log_times: dict[str, float] = {}
            timeout = config.values['measurement_timeout_s']
            self.create_timer(min(0.1, max(0.01, timeout / 2)), self._watchdog)
            self.create_timer(1.0, self._publish_diagnostics)
            self.get_logger().info(
                f"DOB controller up: model {config.values['nominal_model']}, "
                f"fQ {config.q_cutoff_hz:g} Hz, {config.values['rate_hz']:g} Hz, axes "
                f"{plain(config.values['axes'])}, enabled {config.values['enabled']}")

        # -- parameters ----------------------------------------------------------------
        def _declare(self):
            rate = None
            for spec in PARAMS:
                d = ParameterDescriptor(description=spec.full_description(),
                                        read_only=spec.read_only)
                if spec.constraints or spec.choices:
                    d.additional_constraints = (spec.constraints or spec.range_text())
                if spec.kind == 'double':
                    high = spec.high
                    if spec.name == 'q_cutoff_hz' and rate is not None:
                        high = rate / 2
                    d.floating_point_range = [FloatingPointRange(
                        from_value=float(spec.low), to_value=float(high), step=0.0)]
                default = spec.default
                # a value outside the descriptor or of another type raises rclpy's
                # ParameterException: run_node prints it as one line and exits 2
                p = self.declare_parameter(spec.name, default, d)
                if spec.name == 'rate_hz':
                    rate = float(p.value)

        def _values(self, changes=()) -> dict:
            values = {name: self.get_parameter(name).value for name in PARAMS_BY_NAME}
            for p in changes:
                if p.name in PARAMS_BY_NAME:         # use_sim_time and rclpy's own are not ours
                    values[p.name] = p.value
            if values['axes'] is not None:
                values['axes'] = list(values['axes'])
            return values

        def _on_set_parameters(self, params):
            try:
                config = validate(self._values(params))
            except ParamError as err:
                reason = f'refused: {err}; nothing changed'
                self.get_logger().warning(reason)
                return SetParametersResult(successful=False, reason=reason)
            old = self.integrator.config.values
            changed = {p.name: p.value for p in params
                       if p.name in PARAMS_BY_NAME and old.get(p.name) != p.value}
            self.integrator.apply_config(config)
            if changed:
                text = ', '.join(f'{k}: {plain(old.get(k))} -> {plain(v)}'
                                 for k, v in changed.items())
                self.get_logger().info(f'parameters changed ({text}); effective at the next '
                                       'sample, bumpless')
                self._events.append(f'set {text}')
            return SetParametersResult(successful=True)

        # -- inputs ----------------------------------------------------------------------
        def _on_velocity(self, msg, info):      # info: rclpy MessageInfo (2-argument callback)
            t0 = time.perf_counter_ns()
            try:
                stamp = _stamp_ns(msg.header.stamp)
                if not self.integrator.is_new(stamp):
                    self.integrator.on_velocity(stamp, None)    # counted as repeat/older
                    return
                self._last_measurement_wall = time.monotonic()
                lin = msg.twist.linear
                v = (lin.x, lin.y, lin.z)
                answer = self.integrator.on_velocity(stamp, v)
                if answer is None:
                    self._unanswered = (stamp, v, msg.header.stamp)
                    return
                self._unanswered = None
                t_cmd = self._publish(answer, msg.header.stamp)
                self._latency_us.append((time.perf_counter_ns() - t0) * 1e-3)
                src = info.get('source_timestamp') if info else None
                if src:    # the robot's publish time (same host, same clock)
                    m2c = (t_cmd - src) * 1e-3
                    self._m2c_us.append(m2c)
                    if m2c > self.integrator.period_s * 1e6:
                        self._late += 1
                if self._last_stamp is not None:
                    self._stamp_steps.append(stamp - self._last_stamp)
                self._last_stamp = stamp
                self._after_answer()
                if not np.all(np.isfinite(v)):
                    self._log_limited('nonfinite', f'non-finite measured velocity {v}: '
                                      'observer reset, holding position')
            except Exception as err:    # never die on a message
                if self.context.ok():   # (publishing fails harmlessly during shutdown)
                    self._log_limited('velocity', f'measurement dropped: {err!r}')

        def _retry_unanswered(self):
            if self._unanswered is None:
                return
            stamp, v, ros_stamp = self._unanswered
            answer = self.integrator.on_velocity(stamp, v)
            if answer is not None:
                self._unanswered = None
                self._last_stamp = stamp
                self._publish(answer, ros_stamp)
                self._after_answer()

        def _after_answer(self):
            """Log and report (at once, at most 5 times a second) when the conditions change."""
            now = self.integrator.conditions()
            if now == self._conditions:
                return
            for level, text in now:
                if (level, text) not in self._conditions:
                    (self.get_logger().error if level == 2 else
                     self.get_logger().warning)(text)
                    self._events.append(text)
            if not now and self._conditions:
                text = 'running: ' + ', '.join(t.split(':')[0] for _, t in self._conditions) + \
                    ' cleared'
                self.get_logger().info(text)
                self._events.append(text)
            self._conditions = now
            t = time.monotonic()
            if t - self._last_event_diag >= 0.2:
                self._last_event_diag = t
                self._publish_diagnostics()

        def _publish(self, a, ros_stamp):
            cmd = self._cmd
            cmd.header.stamp = ros_stamp
            pos, ori = cmd.pose.position, cmd.pose.orientation
            pos.x, pos.y, pos.z = float(a.position[0]), float(a.position[1]), float(a.position[2])
            ori.x, ori.y, ori.z, ori.w = (float(c) for c in a.orientation)
            self.pub_cmd.publish(cmd)
            t_cmd = time.time_ns()
            vi = self._vi
            vi.header.stamp = ros_stamp
            lin = vi.twist.linear
            lin.x, lin.y, lin.z = float(a.vi[0]), float(a.vi[1]), float(a.vi[2])
            self.pub_vi.publish(vi)
            d = self._d
            d.header.stamp = ros_stamp
            d.vector.x, d.vector.y, d.vector.z = (float(a.d_hat[0]), float(a.d_hat[1]),
                                                  float(a.d_hat[2]))
            self.pub_d.publish(d)
            return t_cmd

        def _on_pose(self, msg):
            try:
                p, q = msg.pose.position, msg.pose.orientation
                if not self.integrator.on_pose((p.x, p.y, p.z), (q.x, q.y, q.z, q.w),
                                               _stamp_ns(msg.header.stamp)):
                    self._log_limited('pose', f'unusable measured pose ({p.x}, {p.y}, {p.z})')
                    return
                self._retry_unanswered()
            except Exception as err:
                self._log_limited('pose', f'pose dropped: {err!r}')

        def _on_reference(self, msg):
            try:
                lin = msg.twist.linear
                ok = self.integrator.add_reference(_stamp_ns(msg.header.stamp),
                                                   (lin.x, lin.y, lin.z))
                if not ok:
                    self._log_limited('reference', 'reference refused: '
                                      + self.integrator.references.last_rejection)
                    return
                self._retry_unanswered()
            except Exception as err:
                self._log_limited('reference', f'reference dropped: {err!r}')

        def _on_diagnostics(self, msg):
            try:
                for st in msg.status:
                    if st.name.split(':')[0] != self.robot_status:
                        continue
                    level = int.from_bytes(st.level, 'little') if isinstance(
                        st.level, bytes) else int(st.level)
                    self._robot_status = (f'{st.name}: {st.message}' if level else '')
                    faulted = st.level == DiagnosticStatus.ERROR
                    if faulted != self.integrator.faulted:
                        if faulted and not self.get_parameter('reset_on_fault').value:
                            continue
                        self.integrator.set_fault(faulted)
                        self._fault_reason = f'{st.name}: {st.message}' if faulted else ''
                        if faulted:
                            text = (f'robot fault ({st.name}: {st.message}): observer reset, '
                                    'commanding the measured position')
                            self.get_logger().error(text)
                        else:
                            text = 'robot fault cleared: restarting from the measured position'
                            self.get_logger().info(text)
                        self._events.append(text)
            except Exception as err:
                self._log_limited('diagnostics', f'diagnostics message dropped: {err!r}')

        # -- watchdog and diagnostics ----------------------------------------------------
        def _watchdog(self):
            # armed once commanding has started: before the first answer there is nothing
            # to hold (the lockstep emulator only repeats its resting stamp meanwhile)
            last = self._last_measurement_wall
            if last is None or self.integrator.holding or self.integrator.last_answer is None:
                return
            timeout = self.integrator.config.values['measurement_timeout_s']
            if time.monotonic() - last > timeout:
                self.integrator.hold()
                text = (f'no measurement for {timeout:g} s: HOLD (no command sent); the next '
                        'measurement resets the observer')
                self.get_logger().warning(text)
                self._events.append(text)
                self._publish_diagnostics()

        def _log_limited(self, key, text, interval=1.0):
            now = time.monotonic()
            if now - self._log_times.get(key, -1e9) >= interval:
                self._log_times[key] = now
                self.get_logger().warning(text)
                self._events.append(text)

        def _publish_diagnostics(self):
            ig = self.integrator
            c = ig.counts
            values = ig.config.values
            st = DiagnosticStatus(name=self.diag_name,
                                  hardware_id=self.get_fully_qualified_name())
            conditions = ig.conditions()
            if ig.faulted:
                st.level, st.message = DiagnosticStatus.ERROR, f'robot fault: {self._fault_reason}'
            elif conditions:
                st.level, st.message = DiagnosticStatus.WARN, conditions[0][1]
            elif ig.last_answer is None:
                st.level = DiagnosticStatus.WARN
                st.message = ('waiting for a first reference' if c['waiting_reference'] else
                              'waiting for measurements')
            else:
                st.level, st.message = DiagnosticStatus.OK, 'running'
            lat = np.array(self._latency_us) if self._latency_us else np.zeros(1)
            m2c = np.array(self._m2c_us) if self._m2c_us else np.zeros(1)
            steps = np.array(self._stamp_steps) if self._stamp_steps else np.zeros(1)
            kv = {
                'nominal_model': values['nominal_model'], 'q_cutoff_hz': values['q_cutoff_hz'],
                'tau_n': values['tau_n'], 'enabled': values['enabled'],
                'axes': ','.join(a for a, on in zip('xyz', values['axes']) if on),
                'callback_latency_p50_us': f'{np.percentile(lat, 50):.1f}',
                'callback_latency_p99_us': f'{np.percentile(lat, 99):.1f}',
                'callback_latency_max_us': f'{lat.max():.1f}',
                'measurement_to_command_p50_us': f'{np.percentile(m2c, 50):.1f}',
                'measurement_to_command_p99_us': f'{np.percentile(m2c, 99):.1f}',
                'measurement_to_command_max_us': f'{m2c.max():.1f}',
                'late_commands': self._late,
                'latency_window_samples': len(self._m2c_us),
                'measured_period_median_ms': f'{np.median(steps) * 1e-6:.4f}',
                'pending_references': ig.references.pending,
                'references_rejected': ig.references.rejected + ig.references.stale,
                'last_event': self._events[-1] if self._events else '',
                'conditions': ' | '.join(t for _, t in conditions) or 'none',
                'robot_status': self._robot_status or 'ok',
                'stalled_axes': ','.join(a for a, s in zip('xyz', ig.guard.stalled) if s),
                'command_lead_m': np.round(ig.guard.last_lead, 6).tolist(),
                'reference_timed_out': ig.references.timed_out,
            }
            kv.update(c)
            if ig.last_answer is not None:
                a = ig.last_answer
                kv.update(vr=np.round(a.vr, 6).tolist(), vi=np.round(a.vi, 6).tolist(),
                          d_hat=np.round(a.d_hat, 6).tolist())
            period_ns = 1e9 / values['rate_hz']
            if len(self._stamp_steps) > 10 and \
                    abs(np.median(steps) - period_ns) > 0.01 * period_ns and \
                    st.level == DiagnosticStatus.OK:
                st.level = DiagnosticStatus.WARN
                st.message = (f'measurement period {np.median(steps) * 1e-6:.3f} ms does not '
                              f"match rate_hz {values['rate_hz']:g}")
            st.values = [KeyValue(key=k, value=str(v)) for k, v in kv.items()]
            arr = DiagnosticArray()
            arr.header.stamp = self.get_clock().now().to_msg()
            arr.status = [st]
            self.pub_diag.publish(arr)

    return DobController()


def main(argv=None) -> int:
    from dob_control.nodes.entry import run_node
    rows = [(p.name, p.default, p.unit, p.description, p.range_text(), p.read_only)
            for p in PARAMS]
    return run_node(_make_node, NODE_NAME, __doc__.strip().split('\n\n')[0], rows, argv)


if __name__ == '__main__':
    raise SystemExit(main())
