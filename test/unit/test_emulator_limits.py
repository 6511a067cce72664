"""
Kinematic limits of the emulator core (ROS-free).

The reach from pose 1, a smooth stop at the singularity, and backing out of a limit with
fault_reaction reject and fault + reset.
"""
import numpy as np
import pytest
from scipy import signal

from dob_control.common.poses import load_poses
from dob_control.control.plant import PIController, TwoMass, inner_loop_tf
from robot_emulator import kinematic_limits as kl
from robot_emulator.emulator import Config, Emulator
from robot_emulator.safety import Command, box_excess

VR_FAST = 0.1185           # m/s, docs/reference.md §4's fast step
STRETCH_Q3 = -np.pi / 2 + np.arctan2(0.08925, 0.593)  # joint 3 with the elbow straight, rad


def _cmd(e, p):
    return Command('base_link', e.stamp_ns, np.asarray(p, float), e.orientation)


def _sigma(arm, q):
    return float(np.linalg.svd(arm.jacobian(q), compute_uv=False)[-1])


def loop_undershoot_per_speed():
    """
    Reverse travel (m per m/s) of the linear loop after its command velocity drops to 0.

    From v to 0 in one step: v * max_t [max_{s<=t} X(s) - X(t)], X the integral of 1 - step(R).
    """
    num, den = inner_loop_tf(PIController(), TwoMass())
    t = np.linspace(0, 2.0, 20001)
    _, y = signal.step((num, den), T=t)
    X = np.cumsum(1 - y) * (t[1] - t[0])
    return float((np.maximum.accumulate(X) - X).max())


@pytest.fixture(scope='module')
def table():
    return kl.reach_table(load_poses())


def test_reach_table_in_the_docstring_is_the_model_s(table):
    """
    The table in kinematic_limits' docstring (and --help, and the README) is up to date.

    It is what the model computes with the current poses and default limits.
    """
    text = kl.format_table(table)
    assert '\n'.join('    ' + line for line in text.split('\n')) in kl.__doc__
    c = Config()
    assert (c.min_sigma, c.joint_limit_margin_rad) == (0.08, 0.02)


def test_fast_step_from_pose1_has_2_s_of_steady_state(table):
    """
    Reference §4's fast step along +x from pose 1, from rest.

    Every command is accepted until the velocity has settled (2 % band) and 2 s more (plus 0.1 s
    margin) have passed.
    """
    assert table[0]['+x'].stop == 'sigma'
    e = Emulator(Config.from_preset('linear', lockstep=True))
    p = e.outputs().position.copy()
    vx, first_refusal = [], None
    for k in range(int(3.0 / e.T)):
        p = p + [VR_FAST * e.T, 0, 0]
        v = e.submit(_cmd(e, p))
        if not v.ok:
            first_refusal = k
            break
        vx.append(e.advance(p).velocity[0])
    vx = np.array(vx)
    outside = np.flatnonzero(np.abs(vx - VR_FAST) > 0.02 * VR_FAST)
    settle_s = (outside[-1] + 1) * e.T
    steady_s = (first_refusal if first_refusal is not None else len(vx)) * e.T - settle_s
    need = VR_FAST * (settle_s + 2.0 + 0.1)
    print(f'fast step: settles in {settle_s:.3f} s, steady for {steady_s:.2f} s; reach +x '
          f"{table[0]['+x'].distance:.3f} m, needed {need:.3f} m")
    assert steady_s >= 2.1
    assert table[0]['+x'].distance >= need
    assert table[0]['-x'].distance >= 0.19       # a reversed step has room too (1.6 s)


def _ramp_into_the_limit(e, speed):
    """
    +x ramp from the reported pose.

    Return the per-step record up to 200 steps after the first refusal (the client keeps ramping:
    those are refused too).
    """
    p = e.outputs().position.copy()
    xs, qs, first = [], [], None
    for k in range(int(0.4 / (speed * e.T))):
        p = p + [speed * e.T, 0, 0]
        v = e.submit(_cmd(e, p))
        if not v.ok and first is None:
            first = (k, v)
        o = e.advance(p if v.ok else None)
        xs.append(o.position[0])
        qs.append(o.joint_positions.copy())
        if first is not None and k >= first[0] + 200:
            break
    assert first is not None, 'never reached the limit'
    return np.array(xs), np.array(qs), first


@pytest.mark.parametrize('reaction', ['reject', 'fault'])
def test_ramp_into_the_singularity_stops_smoothly_and_backs_out(reaction):
    speed = 0.05
    e = Emulator(Config.from_preset('linear', lockstep=True, fault_reaction=reaction))
    x0 = e.outputs().position[0]
    xs, qs, (k_stop, v) = _ramp_into_the_limit(e, speed)
    # refused at the reach the model computes, saying which limit and what is allowed
    assert v.code == 'singularity'
    assert 'min_sigma 0.08' in v.message and 'allowed' in v.message
    reach = kl.reach(e.arm, np.array(load_poses()[0].joints), [1, 0, 0]).distance
    assert abs(speed * e.T * (k_stop + 1) - reach) < 1e-3
    # smooth: joints continuous, on the starting elbow branch, far from the singularity itself
    assert np.abs(np.diff(qs, axis=0)).max() < 2 * speed * e.T / 0.08
    assert np.all(qs[:, 2] > STRETCH_Q3 + 0.2)
    sig = np.array([_sigma(e.arm, q) for q in qs])
    assert sig.min() > 0.9 * e.cfg.min_sigma
    # reported x: monotone while commands are accepted, then only the loop's own settling
    assert np.all(np.diff(xs[:k_stop]) >= 0)
    back = (np.maximum.accumulate(xs) - xs).max()
    bound = loop_undershoot_per_speed() * speed
    print(f'stop at +{xs[k_stop] - x0:.4f} m; reverse travel {back * 1e3:.3f} mm (loop bound '
          f'{bound * 1e3:.3f} mm); sigma min {sig.min():.4f} end {sig[-1]:.4f}')
    assert back <= 1.05 * bound + 1e-6
    assert sig[-1] > e.cfg.min_sigma - 0.003          # settled on the valid side
    if reaction == 'fault':
        assert e.status.fault and 'singularity' in e.status.fault
        assert not e.submit(_cmd(e, e.outputs().position)).ok   # latched
        e.advance(None)
        e.reset_fault()
    else:
        assert e.status.fault is None
        # the client ramped on: those commands are jumps from the held one ('speed'), and the
        # summary still names the limit that holds the robot
        assert e.status.last_code == 'speed' and e.status.limit_code == 'singularity'
        assert 'held at a limit since (singularity: ' in e.status.rejection_summary()
    # a command equal to the reported position is accepted at the limit, and so is the
    # reversed ramp (re-anchored on the reported position), at once and all the way back
    p = e.outputs().position.copy()
    assert e.submit(_cmd(e, p)).ok
    e.advance(p)
    x_stop = e.outputs().position[0]
    for k in range(int(0.1 / (speed * e.T))):
        p = p - [speed * e.T, 0, 0]
        v = e.submit(_cmd(e, p))
        assert v.ok, (k, v)
        e.advance(p)
    assert e.status.fault is None
    assert x_stop - e.outputs().position[0] > 0.09
    assert e.status.limit_code is None             # backed out: inside every limit again


def _drive_to(e, target, speed=0.05):
    p = e.outputs().position.copy()
    d = np.asarray(target, float) - p
    n = int(np.ceil(np.linalg.norm(d) / (speed * e.T)))
    for k in range(n):
        q = p + d * (k + 1) / n
        assert e.submit(_cmd(e, q)).ok
        e.advance(q)
    for _ in range(300):
        e.advance(None)


@pytest.mark.parametrize('limit', ['singularity', 'joint_limits', 'workspace'])
def test_beyond_a_limit_only_commands_that_back_out_are_accepted(limit):
    """
    The limit is tightened at run time with the robot still: it is now beyond it.

    A command equal to the reported position and one that leads away are accepted, one that leads
    further in is refused (naming the limit); with fault_reaction fault after ~/reset too.
    """
    for reaction in ('reject', 'fault'):
        e = Emulator(Config.from_preset('linear', lockstep=True, fault_reaction=reaction))
        # +x stretches the elbow (singularity); -z folds it (joint 3 toward its 0 rad end)
        move = np.array([0, 0, -0.095] if limit == 'joint_limits' else [0.2, 0, 0])
        _drive_to(e, e.outputs().position + move)
        here = e.outputs().position.copy()
        step = 2e-4 * move / np.linalg.norm(move)
        deeper, away = here + step, here - step
        if limit == 'singularity':
            e.reconfigure(min_sigma=e.sigma_min + 0.01)
        elif limit == 'joint_limits':   # joint 3's allowed range now ends below the robot's
            q3 = e.outputs().joint_positions[2]
            e.reconfigure(joint_limit_margin_rad=float(-q3 + 0.005))
        else:
            e.reconfigure(workspace_max=(here[0] - 0.005, 0.7, 1.45))
        v = e.submit(_cmd(e, deeper))
        assert not v.ok and v.code == limit, v
        assert 'allowed' in v.message or 'accepted' in v.message
        e.advance(None)
        if reaction == 'fault':
            assert e.status.fault
            e.reset_fault()
        assert e.submit(_cmd(e, e.outputs().position)).ok, limit
        e.advance(e.outputs().position)
        v = e.submit(_cmd(e, away))
        assert v.ok, v
        e.advance(away)
        assert e.status.fault is None


def test_box_excess():
    lo, hi = (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)
    assert box_excess(np.array([0.5, 0.5, 0.5]), lo, hi) == 0.0
    assert box_excess(np.array([1.3, 0.5, -0.4]), lo, hi) == pytest.approx(0.5)
