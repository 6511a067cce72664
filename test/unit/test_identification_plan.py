"""
The ROS-free sequencing of the identification protocol.

Limits refused up front, commands within the speed limit and continuous, the excitation exactly the
multisine, files named after pose/axis/repetition.
"""
import numpy as np
import pytest

from dob_control.common.poses import load_poses, select_poses

from dob_control.experiments.multisine_plan import PlanLimits, PlanSettings, check_plan

from dob_control.experiments.multisine_protocol import Sequencer
from dob_control.identification.multisine import MultisineDesign, generate

DESIGN = MultisineDesign(period_samples=250, f_min_hz=2.0, f_max_hz=40.0, amplitude=0.02,
                         n_periods=2)


def _settings(**kw):
    base = dict(poses=select_poses(load_poses(), ['1', '4']), axes=('x', 'z'), repetitions=2,
                design=DESIGN, settle_s=0.1)
    base.update(kw)
    return PlanSettings(**base)


def _run(settings, start=None):
    seq = Sequencer(settings, 500.0)
    pos = np.asarray(start if start is not None else settings.poses[0].position, float)
    quat = np.asarray(settings.poses[0].orientation)
    cmds, actions = [], []
    k = 0
    while True:
        c = seq.step(k * 2_000_000, pos, quat)
        if c is None:
            break
        cmds.append(c.position.copy())
        actions += [(k, a) for a in c.actions]
        k += 1
    return np.array(cmds), actions


def test_poses_by_number_and_name():
    poses = select_poses(load_poses(), ['1', 'front_low', 'pose6'])
    assert [p.number for p in poses] == [1, 4, 6]
    with pytest.raises(ValueError, match='unknown pose'):
        select_poses(load_poses(), ['7'])


def test_plan_within_limits_passes_and_over_limits_is_refused():
    limits = PlanLimits(max_speed=1.0, workspace_min=(0.3, -0.7, 0.3),
                        workspace_max=(1.35, 0.7, 1.4))
    assert check_plan(_settings(), limits) == []
    fast = _settings(design=MultisineDesign(amplitude=0.5))
    assert any('max_speed' in w for w in check_plan(fast, PlanLimits(max_speed=0.3)))
    big = _settings(design=MultisineDesign(amplitude=0.6, amplitude_kind='position'))
    assert any('outside the workspace' in w for w in check_plan(big, limits))
    assert any('move_speed' in w for w in check_plan(_settings(move_speed=2.0), limits))
    start_out = check_plan(_settings(), limits, start_position=[2.0, 0.0, 1.0])
    assert any('robot is at' in w for w in start_out)


def test_commands_are_continuous_within_speed_and_play_the_multisine():
    s = _settings()
    cmds, actions = _run(s, start=np.asarray(s.poses[0].position) + [0.05, 0.0, 0.0])
    speed = np.linalg.norm(np.diff(cmds, axis=0), axis=1) * 500.0
    assert speed.max() <= 0.9 * 1.0
    begins = [a for _, a in actions if a[0] == 'begin']
    ends = [a for _, a in actions if a[0] == 'end']
    assert [(e.pose.number, e.axis, e.repetition) for _, e in begins] == [
        (1, 'x', 1), (1, 'x', 2), (1, 'z', 1), (1, 'z', 2),
        (4, 'x', 1), (4, 'x', 2), (4, 'z', 1), (4, 'z', 2)]
    assert len(ends) == 8 and actions[-1][1][0] == 'done'
    assert begins[0][1].file_stem('ident') == 'ident_pose1_x_rep1'
    seq = Sequencer(s, 500.0)
    starts = [(k, a[1]) for k, a in actions if a[0] == 'event'
              and a[1]['event'] == 'excitation_start']
    assert len(starts) == 8
    for k, ev in starts:
        assert ev['stamp_ns'] == k * 2_000_000
        axis = 'xyz'.index(ev['axis'])
        played = cmds[k:k + len(seq.multisine.position), axis] - ev['base_position'][axis]
        np.testing.assert_allclose(played, seq.multisine.position, atol=1e-12)
        other = [i for i in range(3) if i != axis]
        np.testing.assert_allclose(cmds[k:k + 100][:, other],
                                   np.tile(np.asarray(ev['base_position'])[other], (100, 1)))


def test_drift_run_is_centred_and_one_signed():
    d = MultisineDesign(period_samples=250, f_min_hz=2.0, f_max_hz=40.0, amplitude=0.02,
                        n_periods=2, drift_velocity=0.04)
    s = _settings(design=d, poses=select_poses(load_poses(), ['1']), axes=('x',),
                  repetitions=1)
    cmds, actions = _run(s)
    (k, ev), = [(k, a[1]) for k, a in actions if a[0] == 'event'
                and a[1]['event'] == 'excitation_start']
    seq = Sequencer(s, 500.0)
    sl = seq.multisine.measure_slice
    v = np.diff(cmds[k - 1:k + len(seq.multisine.velocity), 0]) * 500.0
    assert v[sl].min() > 0                      # never reverses while measuring
    x = cmds[k:k + len(seq.multisine.velocity), 0]
    centre = 0.5 * (x.min() + x.max())
    assert centre == pytest.approx(s.poses[0].position[0], abs=1e-9)


@pytest.mark.parametrize('alternate', [True, False])
def test_even_repetitions_drift_the_other_way_when_alternating(alternate):
    d = MultisineDesign(period_samples=250, f_min_hz=2.0, f_max_hz=40.0, amplitude=0.02,
                        n_periods=2, drift_velocity=0.04)
    s = _settings(design=d, poses=select_poses(load_poses(), ['1']), axes=('x',),
                  repetitions=3, alternate_drift=alternate)
    cmds, actions = _run(s)
    starts = [(k, a[1]) for k, a in actions
              if a[0] == 'event' and a[1]['event'] == 'excitation_start']
    n = len(Sequencer(s, 500.0).multisine.velocity)
    signs = []
    for k, ev in starts:
        v = np.diff(cmds[k - 1:k + n, 0]) * 500.0
        mean = v[d.transient_periods * d.period_samples:][:d.n_periods * d.period_samples].mean()
        assert mean == pytest.approx(ev['drift_velocity'], rel=1e-9)   # the event says it
        x = cmds[k:k + n, 0]
        assert 0.5 * (x.min() + x.max()) == pytest.approx(s.poses[0].position[0], abs=1e-9)
        signs.append(np.sign(mean))
    assert signs == ([1, -1, 1] if alternate else [1, 1, 1])


def test_a_drift_that_the_multisine_still_reverses_is_refused():
    """
    The Schroeder signal is lopsided (peak +0.0184, trough -0.0200 m/s at 0.02 m/s peak).

    A drift between the two passes a peak-only check but reverses the motion.
    """
    base = dict(period_samples=500, f_min_hz=1.0, f_max_hz=50.0, amplitude=0.02, n_periods=3)
    ms = generate(MultisineDesign(**base))
    per = ms.period_velocity
    between = 0.5 * (per.max() + (-per.min()))
    assert per.max() < between < -per.min()           # the case a peak-only check misses
    limits = PlanLimits(1.0, (0.3, -0.7, 0.3), (1.35, 0.7, 1.4))
    # (drift, alternate, refused): -between alone clears the +0.0184 peak, but alternating
    # also plays +between, which the -0.0200 trough reverses
    for drift, alternate, refused in ((between, False, True), (-between, False, False),
                                      (-between, True, True), (0.04, True, False)):
        s = _settings(design=MultisineDesign(**base, drift_velocity=drift),
                      poses=select_poses(load_poses(), ['1']), axes=('x',), repetitions=2,
                      alternate_drift=alternate)
        problems = check_plan(s, limits)
        assert bool([p for p in problems if 'reverse' in p]) == refused, (drift, problems)


def test_reference_timeout_problem():
    from dob_control.experiments.step_protocol import reference_timeout_problem
    assert reference_timeout_problem(None, 6.0) is None        # not declared
    assert reference_timeout_problem(0.0, 6.0) is None         # off
    assert reference_timeout_problem(10.0, 6.0) is None        # longer than the run
    why = reference_timeout_problem(0.5, 6.0, '/dob_controller')
    assert '0.5 s' in why and '6 s' in why and '-p reference_timeout_s:=0.0' in why


def test_check_axes():
    from dob_control.common.poses import check_axes
    assert check_axes(['x', 'z']) == ('x', 'z')
    for bad in ([], ['q'], ['x', 'x'], ['True']):
        with pytest.raises(ValueError, match='axes'):
            check_axes(bad)
