"""The experiment poses (``config/poses.yaml``) and the Cartesian axes experiments move along."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

AXES = ('x', 'y', 'z')
"""The translational TCP axes, each one independent loop of this model, in this order."""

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
    return Path(__file__).resolve().parents[2] / 'config' / 'poses.yaml'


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
