"""
The multisine run of the `identification` node (docs/reference.md §3): its rclpy side.

`MultisineExperiment` is a part of `dob_control.nodes.identification.Identification` (a
mixin): it checks the plan, answers each measurement step with the command of
`dob_control.experiments.multisine_protocol.Sequencer`, and opens and closes one recording
per (pose, axis, repetition). It uses the node's state and helpers (``self.p``,
``self.recordings``, ``_end_run``, ``_subscribe_raw``, ...).
"""
from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.serialization import serialize_message

from dob_control.common.poses import check_axes, load_poses, select_poses
from dob_control.experiments import identification_params
from dob_control.experiments import multisine_plan as plan
from dob_control.experiments import multisine_protocol as protocol
from dob_control.experiments.run_recordings import COMMAND_TOPIC
from dob_control.experiments.step_protocol import REFERENCE_TOPIC
from dob_control.nodes.identification_topics import TOPICS_ROBOT, stamp_ns


class MultisineExperiment:
    """The ``experiment:=multisine`` methods of the identification node."""

    def _limits(self) -> plan.PlanLimits:
        e = self.emulator_params
        return plan.PlanLimits(float(e.get('max_speed', self.p['max_speed'])),
                               tuple(e.get('workspace_min', self.p['workspace_min'])),
                               tuple(e.get('workspace_max', self.p['workspace_max'])))

    def _setup_multisine(self):
        p = self.p
        try:
            design = identification_params.design(p, self.rate_hz)
            poses = select_poses(load_poses(), list(p['poses']))
        except ValueError as err:
            raise SystemExit(f'bad identification parameters: {err}') from None
        self.plan = plan.PlanSettings(
            poses=poses, axes=check_axes(p['axes']), repetitions=int(p['repetitions']),
            design=design, alternate_drift=bool(p['drift_alternate']),
            move_speed=float(p['move_speed']), move_rot_speed=float(p['move_rot_speed']),
            settle_s=float(p['settle_s']), prefix=p['file_prefix'] or 'ident')
        self.limits = self._limits()
        problems = plan.check_plan(self.plan, self.limits)
        if problems:
            for why in problems:
                self.get_logger().error(f'refused: {why}')
            raise SystemExit("the excitation does not fit the robot's limits "
                             f'(max_speed {self.limits.max_speed:g} m/s, workspace '
                             f'{list(self.limits.workspace_min)}..'
                             f'{list(self.limits.workspace_max)}); nothing was moved')
        emu_pose = self.emulator_params.get('pose')
        if emu_pose is not None and len(poses) == 1 and str(emu_pose) not in (
                str(poses[0].number), poses[0].name):
            self.get_logger().warn(
                f'the emulator runs pose {emu_pose!r} but the plan is for '
                f'{poses[0].label} ({poses[0].name}): the files are named after the plan')
        self.sequencer = protocol.Sequencer(self.plan, self.rate_hz)
        self.n_exp = len(self.sequencer.experiments)
        self.cmd_pub = self.create_publisher(PoseStamped, self._ros(COMMAND_TOPIC), self.qos)
        # only for the end of the run (`close`): a controller listening gets Vr = 0
        self.ref_pub = self.create_publisher(TwistStamped, self._ros(REFERENCE_TOPIC),
                                             self.qos)
        self.create_subscription(PoseStamped, self._ros('/robot/pose'),
                                 self._on_pose_multisine, self.qos)
        self._subscribe_raw(TOPICS_ROBOT[1:])   # /robot/pose is recorded from its callback
        est = self.sequencer.total_steps() / self.rate_hz
        self.get_logger().info(
            f'multisine identification: {self.n_exp} experiments ({len(poses)} poses x '
            f'{len(self.plan.axes)} axes x {self.plan.repetitions}), {design.lines().size} '
            f'lines {design.frequencies_hz()[0]:g}..{design.frequencies_hz()[-1]:g} Hz, '
            f'peak {self.sequencer.multisine.peak_velocity():.4g} m/s; about {est:.0f} s of '
            f'robot time; files in {self.out_dir}/')

    def _first_measurement_problem(self, position) -> tuple[int, str] | None:
        """Return why the run cannot start from the first measurement (status, line), or None."""
        n_pub = self.count_publishers(self._ros('/robot/pose'))
        if n_pub > 1:
            return 1, (f'{n_pub} publishers on /robot/pose: more than one robot on this ROS '
                       'domain; refusing to command')
        why = plan.check_plan(self.plan, self.limits, start_position=position)
        if why:
            for w in why:
                self.get_logger().error(f'refused: {w}')
            return 2, 'refused before moving'
        return None

    def _on_pose_multisine(self, msg):
        self._last_pose_wall = time.monotonic()
        stamp = stamp_ns(msg)
        if self.recordings.recorder is not None:
            self.recordings.recorder.write('/robot/pose', msg, stamp)
        if stamp <= self._last_stamp:
            return                       # a step already answered (resting republish)
        first = self._last_stamp < 0
        self._last_stamp = self._latest_stamp = stamp
        self._last_new_wall = time.monotonic()
        self._armed = True
        pos = np.array([msg.pose.position.x, msg.pose.position.y, msg.pose.position.z])
        quat = np.array([msg.pose.orientation.x, msg.pose.orientation.y,
                         msg.pose.orientation.z, msg.pose.orientation.w])
        problem = self._first_measurement_problem(pos) if first else None
        if problem is not None:
            self._end_run(*problem)
            return
        cmd = self.sequencer.step(stamp, pos, quat)
        if cmd is None or self.recordings.all_done:
            return
        for kind, arg in cmd.actions:
            if kind == 'begin':
                self._begin(arg, stamp)
            elif kind == 'event':
                self._event(arg)
        self._publish_command(stamp, cmd)
        for kind, arg in cmd.actions:
            if kind == 'end':
                self._end(arg, stamp)
            elif kind == 'done':
                self._done()

    def _publish_command(self, stamp, cmd: protocol.PlannedCommand):
        out = PoseStamped()
        out.header.stamp.sec, out.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        out.header.frame_id = self.p['frame_id']
        (out.pose.position.x, out.pose.position.y,
         out.pose.position.z) = (float(v) for v in cmd.position)
        (out.pose.orientation.x, out.pose.orientation.y, out.pose.orientation.z,
         out.pose.orientation.w) = (float(v) for v in cmd.orientation)
        data = serialize_message(out)
        self.cmd_pub.publish(data)
        self._steps += 1
        self.recordings.record_own(COMMAND_TOPIC, PoseStamped, data, stamp)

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
        self.recordings.start(path, settings, stamp)
        rate = self.sequencer.rate_hz
        left = self.sequencer.total_steps() / rate
        elapsed = time.monotonic() - self._wall0
        per_step = elapsed / max(self._steps, 1)
        remaining_steps = (self.n_exp - (exp.index - 1)) * (
            self.sequencer.total_steps() / max(self.n_exp, 1))
        self.get_logger().info(
            f'experiment {exp.index} of {self.n_exp}: {exp.pose.label} ({exp.pose.name}) '
            f'axis {exp.axis} repetition {exp.repetition} -> {path}; about '
            f'{remaining_steps / rate:.0f} s of robot time left'
            + (f', ~{remaining_steps * per_step:.0f} s wall' if self._steps > 100 else '')
            + f' (whole run {left:.0f} s robot time)')

    def _end(self, exp, stamp):
        self.get_logger().info(f'experiment {exp.index} of {self.n_exp} ends at '
                               f'{stamp * 1e-9:.3f} s')
        self._finish(stamp, TOPICS_ROBOT[1:])  # /robot/pose is written in step already

    def _done(self):
        self.get_logger().info(f'all {self.n_exp} experiments done')
        self.recordings.end_of_run()
        self._report(self.recordings.close_drained(time.monotonic()))
