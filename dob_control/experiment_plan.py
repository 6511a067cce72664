"""
Sequencing of the multisine identification protocol (docs/reference.md §3), ROS-free.

The identification node is a thin shell around `Sequencer`: for every measurement step of the
robot (a distinct stamp) it calls `Sequencer.step` with the measured pose and publishes the
one command it returns. The protocol, for each pose of the list:

1. **move** from where the robot is to the pose's TCP position and orientation along a
   minimum-jerk path (position) with a matching spherical interpolation (orientation), at a
   peak speed of ``move_speed`` (m/s; rotation at ``move_rot_speed`` rad/s);
2. for each axis and each repetition:
   a. **settle**: hold the pose for ``settle_s``;
   b. **excite**: play the multisine of `dob_control.multisine` along the axis as the
      desired position around the pose (faded in, whole periods, faded out). With a
      ``drift_velocity`` the run moves at that speed underneath, so that the joints keep
      sliding and Coulomb friction is a constant force instead of a nonlinearity; the run is
      centred on the pose and, with ``alternate_drift``, even repetitions go the other way.

Each (pose, axis, repetition) is one *experiment* and one recording (``begin``/``end``
actions tell the node when to open and close it). Moving with commands, rather than asking an
emulator to jump, is what a real robot allows, keeps the arm's configuration continuous for
the emulator's inverse kinematics, and is checked like any other command against the limits.

`check_plan` refuses, before anything moves, a plan whose excitation or moves would exceed
the speed limit or leave the workspace box.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dob_control.multisine import Multisine, MultisineDesign, generate
from dob_control.plant import AXES

AXIS_INDEX = {a: i for i, a in enumerate(AXES)}


@dataclass(frozen=True)
class PoseTarget:
    """
    A named TCP pose: position (m) and orientation quaternion (x, y, z, w) in base_link.

    ``joints``: the arm's joint angles there (rad, joint_1..joint_6), which the emulator
    starts from.
    """

    name: str
    number: int
    position: tuple
    orientation: tuple
    joints: tuple = ()

    @property
    def label(self) -> str:
        return f'pose{self.number}'


def default_poses_file() -> Path:
    """config/poses.yaml from the installed share directory, else from the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        p = Path(get_package_share_directory('dob_control')) / 'config' / 'poses.yaml'
        if p.is_file():
            return p
    except Exception:  # noqa: BLE001 - not installed as an ament package
        pass
    return Path(__file__).resolve().parent.parent / 'config' / 'poses.yaml'


def load_poses(path=None) -> list[PoseTarget]:
    import yaml
    data = yaml.safe_load(Path(path or default_poses_file()).read_text())
    return [PoseTarget(p['name'], int(p['number']), tuple(map(float, p['position'])),
                       tuple(map(float, p['orientation'])), tuple(map(float, p['joints'])))
            for p in data['poses']]


def select_poses(all_poses: list[PoseTarget], wanted) -> list[PoseTarget]:
    """Poses by number (1..6, as int or str) or name, in the order asked."""
    out = []
    for w in wanted:
        for p in all_poses:
            if str(w) in (str(p.number), p.name, p.label):
                out.append(p)
                break
        else:
            known = ', '.join(f'{p.number}/{p.name}' for p in all_poses)
            raise ValueError(f'unknown pose {w!r}; known: {known}')
    return out


def check_axes(axes) -> tuple:
    """
    ``axes`` as a tuple of distinct names among x, y, z.

    ValueError naming the value otherwise (checked before the node waits for any robot).
    """
    axes = tuple(str(a) for a in axes)
    bad = [a for a in axes if a not in AXIS_INDEX]
    if not axes or bad:
        raise ValueError(f'axes {list(axes)}: each must be one of x, y, z (at least one)'
                         + (f'; got {bad[0]!r}' if bad else ''))
    if len(set(axes)) != len(axes):
        raise ValueError(f'axes {list(axes)}: an axis is listed twice')
    return axes


def axes_from_mask(mask) -> tuple:
    """
    Return the axis names of a parameter ``axes`` given as three booleans for x, y, z.

    ValueError naming the value otherwise.

    Booleans, not names: rcl's YAML parser reads a bare ``y`` as a boolean and PyYAML (what
    ``ros2 param dump`` writes with) writes the string ``y`` bare, so a list of names with
    y does not survive a dump and reload.
    """
    values = list(mask) if isinstance(mask, (list, tuple)) else [mask]
    if len(values) != 3 or not all(isinstance(v, bool) for v in values):
        shown = '[' + ', '.join(str(v).lower() if isinstance(v, bool) else repr(v)
                                for v in values) + ']'
        raise ValueError(f'axes {shown}: must be three booleans for x, y, z, e.g. '
                         '[true, false, false] for x only')
    return check_axes([a for a, on in zip(AXIS_INDEX, values) if on])


def axis_of_direction(direction) -> str:
    """
    Return the axis name of a step direction given as a unit vector along +x, +y or +z.

    ValueError naming the value otherwise.
    """
    values = [float(v) for v in direction]
    for name, i in AXIS_INDEX.items():
        if values == [1.0 if j == i else 0.0 for j in range(3)]:
            return name
    raise ValueError(f'step_direction {values}: must be [1.0, 0.0, 0.0] (x), '
                     '[0.0, 1.0, 0.0] (y) or [0.0, 0.0, 1.0] (z); a step the other way is a '
                     'negative step_velocity')


def reference_timeout_problem(reference_timeout_s, run_s: float,
                              controller_node: str = '/dob_controller') -> str | None:
    """
    Why a step run cannot go ahead with the controller's ``reference_timeout_s`` (s), or None.

    A step experiment publishes its references ahead of their stamps and then stops sending
    (lockstep time does not follow the wall clock), so a controller that ramps ``Vr`` to
    zero after ``reference_timeout_s`` without a new reference would end the step early.
    ``None`` (the controller does not declare the parameter) and 0 (off) are fine, and so is a
    timeout no shorter than the whole run of ``run_s`` s.
    """
    if reference_timeout_s is None or isinstance(reference_timeout_s, bool):
        return None
    try:
        value = float(reference_timeout_s)
    except (TypeError, ValueError):
        return None
    if value <= 0 or value >= run_s:
        return None
    return (f'{controller_node} runs with reference_timeout_s {value:g} s, shorter than this '
            f'{run_s:g} s step run, whose references are sent ahead of time and not '
            f'repeated: start the controller with -p reference_timeout_s:=0.0 (0 = off)')


@dataclass(frozen=True)
class PlanLimits:
    """What the robot accepts: peak TCP speed (m/s) and an axis-aligned workspace box (m)."""

    max_speed: float = 0.5
    workspace_min: tuple = (-1.5, -1.5, 0.0)
    workspace_max: tuple = (1.5, 1.5, 2.0)
    margin: float = 0.9
    """Fraction of ``max_speed`` a plan may use (room for the robot's own tracking error)."""


@dataclass(frozen=True)
class MultisineRun:
    """One experiment of the plan: a multisine along one axis at one pose (one recording)."""

    index: int          # 1-based
    pose: PoseTarget
    axis: str
    repetition: int     # 1-based

    def file_stem(self, prefix: str) -> str:
        return f'{prefix}_{self.pose.label}_{self.axis}_rep{self.repetition}'


@dataclass
class PlanSettings:
    poses: list
    axes: tuple = AXES
    repetitions: int = 5
    design: MultisineDesign = field(default_factory=MultisineDesign)
    move_speed: float = 0.1
    move_rot_speed: float = 0.5
    settle_s: float = 1.0
    prefix: str = 'ident'
    alternate_drift: bool = True
    """Even repetitions drift the other way (``-drift_velocity``): the pairs then cover the
    same stretch in both directions, so direction-dependent effects (friction asymmetry,
    the dynamics changing along the stretch) average out instead of biasing the fit."""

    def design_for(self, exp: 'MultisineRun') -> MultisineDesign:
        """Return one experiment's multisine design (its drift sign, see ``alternate_drift``)."""
        if self.alternate_drift and exp.repetition % 2 == 0 and self.design.drift_velocity:
            return replace(self.design, drift_velocity=-self.design.drift_velocity)
        return self.design


def experiments(settings: PlanSettings) -> list[MultisineRun]:
    out = []
    for pose in settings.poses:
        for axis in settings.axes:
            for rep in range(1, settings.repetitions + 1):
                out.append(MultisineRun(len(out) + 1, pose, axis, rep))
    return out


def check_plan(settings: PlanSettings, limits: PlanLimits,
               start_position=None) -> list[str]:
    """
    Reasons the plan cannot run within ``limits`` (empty list: it can).

    Every multisine the plan plays is checked: with ``alternate_drift`` that is both drift
    directions.
    """
    problems = []
    v_allowed = limits.margin * limits.max_speed
    if settings.move_speed > v_allowed:
        problems.append(f'move_speed {settings.move_speed:g} m/s is above {limits.margin:g} x '
                        f'max_speed = {v_allowed:.4g} m/s')
    for axis in settings.axes:
        if axis not in AXIS_INDEX:
            problems.append(f'unknown axis {axis!r} (use x, y, z)')
    designs = list(dict.fromkeys(settings.design_for(e) for e in experiments(settings)))
    for design in designs or [settings.design]:
        for why in _check_multisine(generate(design), settings, limits, v_allowed):
            if why not in problems:
                problems.append(why)
    if start_position is not None:
        s = np.asarray(start_position, float)
        lo_w, hi_w = np.asarray(limits.workspace_min, float), np.asarray(limits.workspace_max,
                                                                         float)
        if np.any(s < lo_w) or np.any(s > hi_w):
            problems.append(f'the robot is at {s.round(4).tolist()}, outside the workspace')
    return problems


def _check_multisine(ms: Multisine, settings: PlanSettings, limits: PlanLimits,
                     v_allowed: float) -> list[str]:
    """Speed, direction and workspace problems of one multisine at every pose and axis."""
    problems = []
    d = ms.design.drift_velocity
    if ms.peak_velocity() > v_allowed:
        problems.append(f'the multisine{f" (drift {d:+g} m/s)" if d else ""} peaks at '
                        f'{ms.peak_velocity():.4g} m/s, above {limits.margin:g} x max_speed = '
                        f'{v_allowed:.4g} m/s')
    if d:
        slowest = float(np.min(np.sign(d) * ms.velocity[ms.measure_slice]))
        if slowest <= 0:
            problems.append(f"drift_velocity {abs(d):g} m/s does not exceed the multisine's "
                            f'excursion against it: the motion would still reverse (down to '
                            f'{slowest:+.4g} m/s along the drift)')
    lo, hi = ms.position_range()
    lo, hi = lo + ms.centre_offset(), hi + ms.centre_offset()
    lo_w, hi_w = np.asarray(limits.workspace_min, float), np.asarray(limits.workspace_max, float)
    for pose in settings.poses:
        p = np.asarray(pose.position, float)
        if np.any(p < lo_w) or np.any(p > hi_w):
            problems.append(f'{pose.label} ({pose.name}) at {p.round(4).tolist()} is outside '
                            f'the workspace {lo_w.tolist()}..{hi_w.tolist()}')
            continue
        for axis in settings.axes:
            i = AXIS_INDEX.get(axis)
            if i is None:
                continue
            if p[i] + lo < lo_w[i] or p[i] + hi > hi_w[i]:
                problems.append(f'the {axis} excitation at {pose.label} spans '
                                f'{p[i] + lo:.4f}..{p[i] + hi:.4f} m, outside the workspace '
                                f'{lo_w[i]:g}..{hi_w[i]:g} m')
    return problems


# ---------------------------------------------------------------------------------------------
# paths
# ---------------------------------------------------------------------------------------------

def _normalise(q):
    q = np.asarray(q, float)
    return q / np.linalg.norm(q)


def slerp(q0, q1, s: float) -> np.ndarray:
    """Spherical interpolation of unit quaternions (x, y, z, w), shortest way."""
    q0, q1 = _normalise(q0), _normalise(q1)
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        return _normalise(q0 + s * (q1 - q0))
    th = math.acos(min(d, 1.0))
    return (math.sin((1 - s) * th) * q0 + math.sin(s * th) * q1) / math.sin(th)


def quat_angle(q0, q1) -> float:
    d = abs(float(np.dot(_normalise(q0), _normalise(q1))))
    return 2 * math.acos(min(d, 1.0))


def min_jerk(s):
    """Minimum-jerk profile 10 s^3 - 15 s^4 + 6 s^5 on [0, 1]; peak slope 1.875."""
    s = min(max(s, 0.0), 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


@dataclass
class MovePath:
    start: np.ndarray
    goal: np.ndarray
    q_start: np.ndarray
    q_goal: np.ndarray
    n_steps: int

    @classmethod
    def plan(cls, start, q_start, goal, q_goal, rate_hz, speed, rot_speed):
        dist = float(np.linalg.norm(np.asarray(goal) - np.asarray(start)))
        ang = quat_angle(q_start, q_goal)
        duration = max(1.875 * dist / speed, 1.875 * ang / rot_speed, 0.0)
        n = max(int(math.ceil(duration * rate_hz)), 1)
        return cls(np.asarray(start, float), np.asarray(goal, float), _normalise(q_start),
                   _normalise(q_goal), n)

    def at(self, i: int):
        s = min_jerk((i + 1) / self.n_steps)
        return self.start + s * (self.goal - self.start), slerp(self.q_start, self.q_goal, s)


# ---------------------------------------------------------------------------------------------
# the state machine
# ---------------------------------------------------------------------------------------------

@dataclass
class PlannedCommand:
    """What to do for one measurement step: the pose command, and actions for the node."""

    position: np.ndarray
    orientation: np.ndarray
    actions: list = field(default_factory=list)   # ('begin', MultisineRun) / ('end', ...) /
    #                                                ('event', dict) / ('done', None)


class Sequencer:
    """
    Turns measurement steps into pose commands for the whole protocol (module docstring).

    Call `step` once per distinct measurement stamp; ``None`` after the protocol is done.
    """

    def __init__(self, settings: PlanSettings, rate_hz: float):
        self.settings = settings
        self.rate_hz = float(rate_hz)
        self.design = settings.design
        if abs(self.design.rate_hz - self.rate_hz) > 1e-9:
            raise ValueError(f'multisine designed for {self.design.rate_hz} Hz but the robot '
                             f'runs at {self.rate_hz} Hz')
        self.multisine: Multisine = generate(self.design)
        self._multisines = {self.design: self.multisine}
        self.experiments = experiments(settings)
        self._settle_steps = int(round(settings.settle_s * self.rate_hz))
        self._gen = None
        self.current: MultisineRun | None = None
        self.done = False

    def multisine_for(self, exp: MultisineRun) -> Multisine:
        """Return the generated multisine of one experiment (cached per design)."""
        d = self.settings.design_for(exp)
        if d not in self._multisines:
            self._multisines[d] = generate(d)
        return self._multisines[d]

    def total_steps(self, first_move_steps: int = 0) -> int:
        """Count the steps of the protocol from now (moves estimated from the pose distances)."""
        per = self._settle_steps + len(self.multisine.velocity) + 2 * int(
            1.875 * abs(self.multisine.centre_offset()) / self.settings.move_speed
            * self.rate_hz)
        moves = first_move_steps
        poses = self.settings.poses
        for a, b in zip(poses, poses[1:]):
            moves += MovePath.plan(a.position, a.orientation, b.position, b.orientation,
                                   self.rate_hz, self.settings.move_speed,
                                   self.settings.move_rot_speed).n_steps
        return per * len(self.experiments) + moves

    def step(self, stamp_ns: int, position, orientation) -> PlannedCommand | None:
        if self.done:
            return None
        if self._gen is None:
            self._gen = self._run(np.asarray(position, float), np.asarray(orientation, float))
            next(self._gen)
        try:
            return self._gen.send(stamp_ns)
        except StopIteration:
            self.done = True
            return None

    def _run(self, position, orientation):
        """Generate the commands: receive each step's stamp, yield its `PlannedCommand`."""
        stamp = yield
        pos, quat = position, orientation
        s = self.settings
        for pose in s.poses:
            goal, q_goal = np.asarray(pose.position, float), _normalise(pose.orientation)
            path = MovePath.plan(pos, quat, goal, q_goal, self.rate_hz, s.move_speed,
                                 s.move_rot_speed)
            for i in range(path.n_steps):
                p, q = path.at(i)
                acts = [('event', dict(event='move', pose=pose.label, steps=path.n_steps,
                                       stamp_ns=stamp))] if i == 0 else []
                stamp = yield PlannedCommand(p, q, acts)
            pos, quat = goal, q_goal
            for exp in (e for e in self.experiments if e.pose == pose):
                self.current = exp
                axis = AXIS_INDEX[exp.axis]
                ms = self.multisine_for(exp)
                d = ms.design
                base = goal.copy()
                base[axis] += ms.centre_offset()   # centre a drifting run
                acts = [('begin', exp)]
                to_base = MovePath.plan(goal, q_goal, base, q_goal, self.rate_hz,
                                        s.move_speed, s.move_rot_speed)
                if np.any(base != goal):
                    for i in range(to_base.n_steps):
                        p, q = to_base.at(i)
                        stamp = yield PlannedCommand(p, q, acts)
                        acts = []
                for i in range(self._settle_steps):
                    stamp = yield PlannedCommand(base, q_goal, acts)
                    acts = []
                start = dict(event='excitation_start', stamp_ns=stamp, pose=pose.label,
                             pose_name=pose.name, axis=exp.axis, repetition=exp.repetition,
                             index=exp.index, rate_hz=d.rate_hz,
                             period_samples=d.period_samples, n_periods=d.n_periods,
                             transient_periods=d.transient_periods,
                             fadeout_periods=d.fadeout_periods,
                             drift_velocity=d.drift_velocity,
                             lines=d.lines().tolist(),
                             line_amplitude=ms.line_amplitude,
                             base_position=base.tolist())
                acts = [('event', start)]
                for offset in ms.position:
                    p = base.copy()
                    p[axis] += offset
                    stamp = yield PlannedCommand(p, q_goal, acts)
                    acts = []
                # back to the pose (a drifting run ends away from it)
                last = base.copy()
                last[axis] += ms.position[-1]
                back = MovePath.plan(last, q_goal, goal, q_goal, self.rate_hz, s.move_speed,
                                     s.move_rot_speed)
                acts = [('event', dict(event='excitation_end', stamp_ns=stamp,
                                       index=exp.index))]
                for i in range(back.n_steps):
                    p, q = back.at(i)
                    stamp = yield PlannedCommand(p, q, acts)
                    acts = []
                stamp = yield PlannedCommand(goal, q_goal, [('end', exp)])
                self.current = None
        yield PlannedCommand(pos, quat, [('done', None)])
