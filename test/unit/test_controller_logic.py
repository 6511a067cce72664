"""ROS-free tests of the controller's parameters, reference schedule and sample loop."""
import numpy as np
import pytest

from dob_control.common.parameter_table import ParameterError
from dob_control.control.nominal_models import Proposed, Reduced
from dob_control.controller.core import CommandIntegrator
from dob_control.controller.params import DEFAULTS, TABLE, validate
from dob_control.controller.references import ReferenceSchedule

T_NS = 2_000_000


def test_defaults_validate_and_every_parameter_is_documented():
    cfg = validate({})
    assert cfg.model == Proposed(0.01875)
    assert cfg.period_s == pytest.approx(0.002)
    for p in TABLE:
        assert p.description
        if p.type == 'double':
            assert p.unit and p.bounds is not None and p.bounds[1] > p.bounds[0]


@pytest.mark.parametrize('change, words', [
    ({'nominal_model': 'pid'}, ['nominal_model', "'pid'", 'none, full, reduced, proposed']),
    ({'tau_n': 0.0}, ['tau_n = 0 s', '> 0']),
    ({'tau_n': -0.01}, ['tau_n = -0.01', 'out of range']),
    ({'tau_n': float('nan')}, ['tau_n = nan']),
    ({'q_cutoff_hz': 250.0}, ['q_cutoff_hz = 250', 'Nyquist', '250']),
    ({'q_cutoff_hz': 0.0}, ['q_cutoff_hz = 0', '> 0']),
    ({'full_b2': 0.0}, ['full model', 'full_b2=0', 'unstable']),
    ({'full_ki': 0.0}, ['full model', 'full_ki=0', 'unstable']),
    ({'kpn': 0.0}, ['kpn = 0', '> 0']),
    ({'mrn': 0.0}, ['reduced model', 'mrn=0', 'relative degree one']),
    ({'axes': [True, 'y', True]}, ['axes', "element 1 (y) = 'y' is not true or false",
                                   '3 booleans for x, y, z']),
    ({'axes': [True, True]}, ['axes = [true, true]', '2 values given']),
    ({'enabled': 1}, ['enabled', 'true or false']),
    ({'rate_hz': 0.5}, ['rate_hz', 'out of range']),
])
def test_each_refusal_names_the_value_and_what_is_allowed(change, words):
    with pytest.raises(ParameterError) as err:
        validate(change)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


def test_cutoff_limit_follows_the_rate():
    # without an observer: the loop check (which refuses 400 Hz with a DOB) has no say
    validate({'rate_hz': 1000.0, 'q_cutoff_hz': 400.0, 'nominal_model': 'none'})
    with pytest.raises(ParameterError, match='Nyquist'):
        validate({'rate_hz': 500.0, 'q_cutoff_hz': 400.0, 'nominal_model': 'none'})


def test_axes_give_the_mask():
    assert validate({'axes': [True, False, True]}).axes_mask.tolist() == [True, False, True]
    assert validate({'enabled': False}).axes_mask.tolist() == [True] * 3   # enabled: hold


def test_reference_schedule_applies_newest_due_stamp():
    s = ReferenceSchedule(3)
    s.add(2_000_000_000, [1, 0, 0], now_ns=0)
    s.add(1_000_000_000, [0.5, 0, 0], now_ns=0)
    s.add(3_000_000_000, [2, 0, 0], now_ns=0)
    assert s.at(500_000_000).tolist() == [0, 0, 0]
    assert s.at(1_000_000_000).tolist() == [0.5, 0, 0]
    assert s.at(2_500_000_000).tolist() == [1, 0, 0]
    # stamp 0 = now; an older stamp than the one in effect is stale
    assert s.add(0, [7, 0, 0], now_ns=2_600_000_000)
    assert s.at(2_600_000_000).tolist() == [7, 0, 0]
    assert not s.add(1_500_000_000, [9, 0, 0], now_ns=2_600_000_000) and s.stale == 1
    assert s.at(3_000_000_000).tolist() == [2, 0, 0]
    assert not s.add(0, [np.nan, 0, 0], now_ns=0) and s.rejected == 1


def _integrator(**values):
    v = dict(DEFAULTS, reference_timeout_s=0.0)   # references published once, kept
    v.update(values)
    return CommandIntegrator(validate(v))


def test_each_stamp_answered_once_and_integration_from_measured_pose():
    ig = _integrator(nominal_model='none')
    p0 = np.array([0.8, 0.1, 0.9])
    assert ig.on_velocity(0, [0, 0, 0]) is None               # no pose yet
    ig.on_pose(p0, [0, 0, 0, 2.0])
    assert ig.on_velocity(0, [0, 0, 0]) is None               # no reference yet
    ig.add_reference(0, [0.05, 0, 0])
    a = ig.on_velocity(0, [0, 0, 0])
    assert a is not None and a.stamp_ns == 0
    np.testing.assert_allclose(a.position, p0 + [0.05 * 0.002, 0, 0])
    np.testing.assert_allclose(a.orientation, [0, 0, 0, 1])
    assert ig.on_velocity(0, [0, 0, 0]) is None                # repeat of the resting state
    assert ig.counts['repeated'] == 1
    b = ig.on_velocity(T_NS, [0.05, 0, 0])
    np.testing.assert_allclose(b.position, p0 + [2 * 0.05 * 0.002, 0, 0])
    # an older stamp: the robot restarted (a new session, waiting for its pose and reference)
    assert ig.on_velocity(T_NS // 2, [0, 0, 0]) is None and ig.counts['older'] == 1
    assert ig.counts['restarts'] == 1 and ig.counts['waiting_pose'] == 2


def _run(ig, n, plant_state, dist=0.01, start=0, wall=np.inf, max_jump=np.inf, sway=None,
         noise=None):
    """
    First-order robot v+ = a v + (1 - a)(vi - dist) in the loop; returns the answers.

    The measured pose of each sample is given with its stamp; a command beyond x = `wall` is
    rejected (the robot holds its last accepted command), and so is one more than `max_jump` (m)
    from the last accepted command (a robot's speed check). ``sway(k)``: a velocity (m/s) the
    robot adds of its own at sample k, whatever it is commanded; ``noise()``: measurement noise
    added to the measured velocity.
    """
    a_ = np.exp(-0.002 / 0.02)
    out = []
    if 'p' not in plant_state:
        plant_state['p'] = ig.measured_position.copy()
        plant_state['accepted'] = plant_state['p'].copy()
    for k in range(start, start + n):
        own = np.zeros(3) if sway is None else sway(k)
        measured = plant_state['v'] + own + (0.0 if noise is None else noise())
        ig.on_pose(plant_state['p'], [0, 0, 0, 1], k * T_NS)
        ans = ig.on_velocity(k * T_NS, measured)
        ok = ans.position[0] <= wall and \
            np.abs(ans.position - plant_state['accepted']).max() <= max_jump
        cmd = ans.position if ok else plant_state['accepted']
        plant_state['rejected'] = plant_state.get('rejected', 0) + (not ok)
        vi = (cmd - plant_state['accepted']) / 0.002
        plant_state['accepted'] = cmd.copy()
        plant_state['v'] = a_ * plant_state['v'] + (1 - a_) * (vi - dist)
        plant_state['p'] = plant_state['p'] + (plant_state['v'] + own) * 0.002
        out.append(ans)
    return out


@pytest.mark.parametrize('new', [
    dict(nominal_model='reduced', kpn=100.0, kin=400.0, mrn=2.5, brn=20.0),
    dict(nominal_model='proposed', tau_n=0.03),
    dict(nominal_model='none'),
    dict(q_cutoff_hz=7.5),
    dict(axes=[False, True, False]),
])
def test_changes_are_bumpless(new):
    # the test robot's constant velocity disturbance (0.01 m/s) moves it away from its
    # command without bound (a force disturbance would not): no lead bound here
    ig = _integrator(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=7.5,
                     max_command_lead_m=1.0)
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.0393, 0, 0])
    state = {'v': np.zeros(3)}
    before = _run(ig, 1500, state)
    ig.apply_config(validate(dict(ig.config.values, **new)))
    after = _run(ig, 20, state, start=1500)
    jump = np.abs(after[0].vi - before[-1].vi).max()
    steady = np.abs(before[-1].vi - before[-2].vi).max()
    assert jump <= 0.05 * 0.0393 and jump < 10 * steady + 1e-6, (jump, steady)


def test_nonfinite_measurement_holds_position_and_resets():
    ig = _integrator()
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.04, 0, 0])
    a = ig.on_velocity(0, [0, 0, 0])
    b = ig.on_velocity(T_NS, [np.nan, 0, 0])
    np.testing.assert_array_equal(b.position, a.position)
    assert b.vi.tolist() == [0, 0, 0] and ig.counts['nonfinite'] == 1
    c = ig.on_velocity(2 * T_NS, [0, 0, 0])
    assert np.all(np.isfinite(c.position))


def test_fault_commands_measured_position_then_restarts_from_it():
    ig = _integrator()
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.04, 0, 0])
    state = {'v': np.zeros(3)}
    _run(ig, 50, state)
    ig.set_fault(True)
    ig.on_pose([0.81, 0, 0.9], [0, 0, 0, 1])
    a = ig.on_velocity(50 * T_NS, [0, 0, 0])
    np.testing.assert_allclose(a.position, [0.81, 0, 0.9])
    assert a.d_hat.tolist() == [0, 0, 0]
    ig.set_fault(False)
    b = ig.on_velocity(51 * T_NS, [0, 0, 0])       # held until a fresh reference
    np.testing.assert_allclose(b.position, [0.81, 0, 0.9])
    ig.add_reference(0, [0.04, 0, 0])
    c = ig.on_velocity(52 * T_NS, [0, 0, 0])
    np.testing.assert_allclose(c.position, [0.81 + 0.04 * 0.002, 0, 0.9])


def test_hold_resets_and_continues_from_the_last_command():
    ig = _integrator()
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.04, 0, 0])
    state = {'v': np.zeros(3)}
    last = _run(ig, 50, state)[-1]
    ig.hold()
    assert ig.holding
    assert ig.on_velocity(60 * T_NS, [0, 0, 0]) is None     # waits for the pose of stamp 60
    ig.on_pose(state['p'], [0, 0, 0, 1], 60 * T_NS)
    a = ig.on_velocity(60 * T_NS, [0, 0, 0])
    assert not ig.holding and ig.counts['holds'] == 1 and ig.counts['gaps'] == 1
    np.testing.assert_allclose(a.position, last.position + a.vi * 0.002)


def test_clamps():
    ig = _integrator(d_limit=0.01, max_command_speed=0.05, nominal_model='proposed')
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.2, 0, 0])
    a = ig.on_velocity(0, [0, 0, 0])
    assert abs(a.vi[0]) <= 0.05 + 1e-12 and ig.counts['vi_clamped'] == 1
    for k in range(1, 200):
        a = ig.on_velocity(k * T_NS, [-1.0, 0, 0])      # a huge disturbance
        assert np.all(np.abs(a.d_hat) <= 0.01 + 1e-12)
    assert ig.counts['d_clamped'] > 0


def test_reduced_paper_figures_and_switch_values():
    cfg = validate({'nominal_model': 'reduced', 'kpn': 100.0, 'kin': 400.0, 'mrn': 2.5,
                    'brn': 20.0})
    assert cfg.model == Reduced(100.0, 400.0, 2.5, 20.0)
    assert cfg.model.tau_n() == pytest.approx(0.05)


@pytest.mark.parametrize('name', ['dob_proposed', 'dob_proposed_analysis', 'dob_reduced',
                                  'dob_none', 'dob_full'])
def test_parameter_files_validate(name):
    import yaml
    from pathlib import Path
    path = Path(__file__).resolve().parents[2] / 'config' / f'{name}.yaml'
    values = yaml.safe_load(path.read_text())['/**']['ros__parameters']
    cfg = validate(values)
    assert cfg.values['nominal_model'] == name.split('_')[1]
    if 'axes' in values:
        assert values['axes'] == [True, True, True]


def test_older_stamps_start_a_new_session_that_waits_for_a_fresh_reference():
    """A robot whose stamps go back restarted: its old reference does not move it."""
    ig = _integrator()
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.04, 0, 0])
    ig.add_reference(1_000 * T_NS, [0.08, 0, 0])           # scheduled for the old run
    state = {'v': np.zeros(3)}
    _run(ig, 50, state)
    assert ig.on_velocity(0, [0, 0, 0]) is None            # e.g. the emulator was restarted
    assert ig.counts['restarts'] == 1 and ig.counts['references_dropped'] == 1
    assert ig.references.pending == 0 and not ig.references.any_received
    assert ig.conditions()[0][1].startswith('waiting for a fresh reference: the robot '
                                            'restarted')
    assert ig.take_events()[0].startswith('the robot restarted (its stamps went back')
    ig.on_pose([0.7, 0, 0.9], [0, 0, 0, 1], 0)             # the new session's pose
    assert ig.on_velocity(0, [0, 0, 0]) is None            # nothing commanded: no reference
    assert ig.counts['waiting_reference'] == 1
    ig.add_reference(0, [0.03, 0, 0])                      # a fresh one
    a = ig.on_velocity(0, [0, 0, 0])
    np.testing.assert_allclose(a.position, [0.7 + 0.03 * 0.002, 0, 0.9])
    assert a.vr.tolist() == [0.03, 0, 0] and not ig.conditions()
    # the old run's pending reference is gone: still the fresh one long after its stamp
    ig.on_pose([0.7, 0, 0.9], [0, 0, 0, 1])
    assert ig.on_velocity(2_000 * T_NS, [0, 0, 0]).vr.tolist() == [0.03, 0, 0]


def test_a_reset_robot_holds_until_a_fresh_reference_then_moves_on_it():
    ig = _integrator(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=7.5)
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.04, 0, 0])
    state = {'v': np.zeros(3)}
    _run(ig, 100, state)
    ig.set_fault(True)
    _run(ig, 50, state, start=100)
    ig.add_reference(0, [0.05, 0, 0])                      # during the fault: not fresh
    ig.set_fault(False)                                     # the robot was reset
    assert ig.take_events()[0].startswith('the robot was reset: its reference and 1 pending '
                                          'forgotten')
    assert ig.conditions()[0][1] == ('waiting for a fresh reference: the robot was reset '
                                     '(holding, Vi = 0)')
    after = _run(ig, 100, state, start=150)
    assert all(a.vi.tolist() == [0, 0, 0] and a.d_hat.tolist() == [0, 0, 0] for a in after)
    assert all(a.vr.tolist() == [0, 0, 0] for a in after)
    assert all(a.position.tolist() == after[0].position.tolist() for a in after)   # holds
    ig.add_reference(0, [0.03, 0, 0])                      # fresh: moves on it
    moving = _run(ig, 300, state, start=250)
    assert moving[0].vr[0] == 0.03 and not ig.conditions()
    assert abs(state['v'][0] - 0.03) < 0.003


def test_without_require_reference_a_reset_drops_the_reference_to_zero():
    ig = _integrator(nominal_model='none', require_reference=False)
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.04, 0, 0])
    state = {'v': np.zeros(3)}
    _run(ig, 10, state, dist=0.0)
    ig.set_fault(True)
    ig.set_fault(False)
    a = _run(ig, 1, state, dist=0.0, start=10)[0]
    assert a.vr.tolist() == [0, 0, 0]
    assert ig.conditions()[0][1].endswith('(Vr = 0 until then)')


def test_a_hold_keeps_the_reference():
    """Measurements that stop for a moment are the same run: the reference stays."""
    ig = _integrator()
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.04, 0, 0])
    state = {'v': np.zeros(3)}
    _run(ig, 50, state)
    ig.hold()
    a = _run(ig, 1, state, start=100)[0]
    assert a.vr.tolist() == [0.04, 0, 0] and ig.counts['references_dropped'] == 0


# -- staying with the robot (LeadGuard), enabled: false, reference timeout -------------------

def test_a_robot_at_a_limit_stalls_the_axis_and_backs_out_at_once():
    """A wall at x = 0.85 m: the robot rejects every command beyond it and holds."""
    ig = _integrator(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=7.5)
    bound = ig.config.values['max_command_lead_m']
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.1, 0, 0])
    state = {'v': np.zeros(3)}
    out, leads = [], []
    for k in range(1300):                      # stalls at ~0.65 s, retries after 1 s
        p = state.get('p', ig.measured_position).copy()
        out += _run(ig, 1, state, dist=0.0, wall=0.85, start=k)
        leads.append(abs(out[-1].position[0] - p[0]))
    assert ig.guard.stalled[0] and ig.conditions()[0][0] == 1
    assert 'x (+)' in ig.conditions()[0][1] and 'max_command_lead_m' in ig.conditions()[0][1]
    assert max(leads) <= bound + 1e-12 and ig.counts['stalls'] == 2
    # while stalled (the last 0.4 s, inside stall_retry_s): the command sits at the measured
    # position and no estimate builds up
    tail = out[-200:]
    assert max(abs(a.d_hat[0]) for a in tail) == 0.0
    assert max(abs(a.position[0] - 0.85) for a in tail) < 1e-3
    # the reference reverses: the very next command leads away from the wall
    ig.add_reference(0, [-0.1, 0, 0])
    back = _run(ig, 500, state, dist=0.0, wall=0.85, start=1500)
    assert back[0].position[0] < out[-1].position[0] and not ig.guard.stalled[0]
    assert state['p'][0] < 0.85 - 0.04                      # the robot came back


def test_axes_without_a_reference_hold_while_another_axis_is_stalled():
    """
    An x-only reference into a wall: the robot holds the whole pose, and sways on z.

    The robot rejects every command beyond x = 0.85 m (the pose command as a whole: it holds
    the last accepted one) and its z position sways by +-1.06 mm (2 mm/s at 0.3 Hz) while
    held. The z observer must not integrate that sway into a command the robot never takes:
    over 20 s the z command stays within the sway (2.2 mm) of the measured z, held with x
    (a companion, not a stall of its own); without that it walked to the 20 mm bound. Once
    the reference reverses and x has left the wall for stall_retry_s, y and z resume.
    """
    ig = _integrator(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=7.5)
    rng = np.random.default_rng(3)
    ig.on_pose([0.8, 0.0, 0.9], [0, 0, 0, 1])
    state = {'v': np.zeros(3)}

    def sway(k):
        return np.array([0.0, 0.0, 2e-3 * np.sin(2 * np.pi * 0.3 * k * 0.002)])

    def run(ks, vr):
        ig.add_reference(0, vr)
        worst, own_z = 0.0, False
        for k in ks:
            a = _run(ig, 1, state, dist=0.0, start=k, wall=0.85, max_jump=0.002, sway=sway,
                     noise=lambda: rng.normal(0.0, 1e-3, 3))[0]
            own_z |= bool(ig.guard.stalled[2] and not ig.guard.companion[2])
            if k * 0.002 > 1.0:
                worst = max(worst, abs(a.position[2] - state['p'][2]))
        return worst, own_z

    worst, own_z = run(range(10000), [0.1, 0, 0])
    assert ig.counts['stalls'] >= 10                  # x stalled, retried, stalled again
    assert worst < 0.0025 and not own_z, (worst, own_z)
    assert list(ig.guard.companion) == [False, True, True]
    text = ig.conditions()[0][1]
    assert 'robot not following on x (+)' in text or 'held after a stall' in text, text
    assert 'y, z (Vr = 0) held' in text
    run(range(10000, 11500), [-0.1, 0, 0])            # backs out; 1 s later y, z resume
    assert not ig.guard.stalled.any() and not ig.conditions()
    assert state['p'][0] < 0.85 - 0.1


def test_the_command_never_leads_the_measured_position_by_more_than_the_bound():
    ig = _integrator(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=7.5,
                     max_command_lead_m=0.01)
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.15, 0, 0])
    state = {'v': np.zeros(3)}
    prev = ig.measured_position.copy()
    for k in range(2000):          # a wall, and a disturbance that drifts the robot away
        if k == 1000:
            ig.add_reference(0, [-0.15, 0, 0])
        p = state.get('p', ig.measured_position).copy()
        a = _run(ig, 1, state, dist=0.05, start=k, wall=0.9)[0]
        lead, before = np.abs(a.position - p), np.abs(prev - p)
        # within the bound, or (the robot drifted off while held) not moving away from it
        assert np.all((lead <= 0.01 + 1e-12) | (lead <= before + 1e-12)), (k, lead, before)
        prev = a.position.copy()
    assert ig.counts['stalls'] >= 1


def test_a_stall_retries_after_stall_retry_s():
    ig = _integrator(nominal_model='none', stall_retry_s=0.2)
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.1, 0, 0])
    state = {'v': np.zeros(3)}
    _run(ig, 600, state, dist=0.0, wall=0.82)
    stalls = ig.counts['stalls']
    _run(ig, 1000, state, dist=0.0, wall=0.82, start=600)
    assert ig.counts['stalls'] > stalls                      # tried again, stalled again
    # the wall goes away (the robot was only held): the axis moves on after a retry
    _run(ig, 1000, state, dist=0.0, start=1600)
    assert state['p'][0] > 0.9


def test_enabled_false_holds_at_the_measured_pose_at_once():
    ig = _integrator(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=7.5)
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.1, 0.05, 0])
    state = {'v': np.zeros(3)}
    before = _run(ig, 500, state, dist=0.0)
    ig.apply_config(validate(dict(ig.config.values, enabled=False)))
    vmax = ig.config.values['max_command_speed']
    p_disable = state['p'].copy()
    held = _run(ig, 500, state, start=500, dist=0.0)
    # motion stops at once: from the first answer on, the command stands still and the
    # robot comes to rest at it, within the lead bound of where it was measured
    assert all(a.vi.tolist() == [0, 0, 0] for a in held) and vmax > 0
    np.testing.assert_array_equal(held[-1].position, before[-1].position)
    lead = ig.config.values['max_command_lead_m']
    assert np.abs(held[-1].position - p_disable).max() <= lead
    assert np.abs(state['v']).max() < 1e-3 and held[-1].d_hat.tolist() == [0, 0, 0]
    assert 'enabled: false' in ig.conditions()[0][1]
    ig.apply_config(validate(dict(ig.config.values, enabled=True)))
    after = _run(ig, 300, state, start=1000, dist=0.0)
    assert after[-1].vi[0] > 0.09 and not ig.conditions()


def test_a_stopped_reference_stream_ramps_to_zero():
    ig = _integrator(nominal_model='none', reference_timeout_s=0.5, reference_ramp_s=0.2)
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.05, 0, 0])
    state = {'v': np.zeros(3)}
    out = _run(ig, 500, state, dist=0.0)                     # 1.0 s
    vr = np.array([a.vr[0] for a in out])
    t = np.arange(500) * 0.002
    np.testing.assert_allclose(vr[t <= 0.5], 0.05)
    ramp = (t > 0.5) & (t < 0.7)
    np.testing.assert_allclose(vr[ramp], 0.05 * (1 - (t[ramp] - 0.5) / 0.2), atol=1e-12)
    assert np.all(vr[t >= 0.7] == 0)
    assert ig.references.timed_out and 'reference stream stopped' in ig.conditions()[0][1]
    assert ig.counts['reference_timeouts'] == 1
    ig.add_reference(0, [0.03, 0, 0], )                      # the stream resumes
    a = _run(ig, 1, state, dist=0.0, start=500)[0]
    assert a.vr[0] == 0.03 and not ig.conditions()


def test_a_stopped_reference_stream_holds_the_robot_once_the_ramp_is_over():
    """
    The observer's estimate does not leak on as motion after the stream stopped.

    With a disturbance the observer has learnt (a constant -0.01 m/s), Vr = 0 alone would leave
    Vi at the observer's estimate. Once the ramp is over Vi is exactly 0 (a position interface
    then holds its last command), and the next reference resumes with a fresh observer.
    """
    ig = _integrator(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=7.5,
                     reference_timeout_s=0.5, reference_ramp_s=0.2)
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.05, 0, 0])
    state = {'v': np.zeros(3)}
    out = _run(ig, 500, state, dist=-0.01)                   # 1.0 s
    t = np.arange(500) * 0.002
    vi = np.array([a.vi[0] for a in out])
    assert abs(out[349].d_hat[0]) > 0.001                    # learnt before the stream stops
    assert np.all(vi[t >= 0.7] == 0.0)
    assert ig.references.stopped and 'holding position' in ig.conditions()[0][1]
    ig.add_reference(0, [0.03, 0, 0])                        # the stream resumes
    again = _run(ig, 200, state, dist=-0.01, start=500)
    assert again[0].vr[0] == 0.03 and not ig.references.stopped and not ig.conditions()
    # moving again, the observer compensating: the toy plant runs at Vi + 0.01 m/s
    assert abs(again[-1].vi[0] - 0.02) < 0.002


def test_a_first_reference_stamped_0_is_fresh_on_a_wall_clock_robot():
    """
    A `ros2 topic pub` reference (stamp 0) takes effect without a spurious timeout.

    The controller waits for it answering nothing, so 'now' is the newest measurement seen:
    with robot stamps on the wall clock (1.8e18 ns) the first message must not count as
    stopped long ago.
    """
    ig = _integrator(nominal_model='none', reference_timeout_s=0.5, reference_ramp_s=0.2)
    t0 = 1_797_000_000 * 10**9
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1], t0)
    assert ig.on_velocity(t0, [0, 0, 0]) is None and ig.counts['waiting_reference'] == 1
    ig.add_reference(0, [0.05, 0, 0])
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1], t0 + T_NS)
    a = ig.on_velocity(t0 + T_NS, [0, 0, 0])
    assert a.vr[0] == 0.05 and not ig.references.timed_out and not ig.conditions()
    assert ig.counts['reference_timeouts'] == 0


def test_reference_timeout_off_keeps_the_last_reference():
    ig = _integrator(nominal_model='none', reference_timeout_s=0.0)
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.05, 0, 0])
    out = _run(ig, 1000, {'v': np.zeros(3)}, dist=0.0)
    assert out[-1].vr[0] == 0.05


def test_a_future_reference_is_fresh_from_its_stamp():
    s = ReferenceSchedule(3)
    s.add(2_000_000_000, [1, 0, 0], now_ns=0)
    timeout = 500_000_000
    assert s.at(2_400_000_000, timeout, 0).tolist() == [1, 0, 0]
    assert s.at(2_500_000_000, timeout, 0).tolist() == [1, 0, 0]    # steps of 0.1 s at most
    assert s.at(2_600_000_000, timeout, 0).tolist() == [0, 0, 0] and s.timed_out


def test_a_measurement_waits_for_the_pose_of_its_stamp():
    ig = _integrator(nominal_model='none')
    ig.add_reference(0, [0.05, 0, 0])
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1], 0)
    assert ig.on_velocity(0, [0, 0, 0]) is not None
    assert ig.on_velocity(T_NS, [0, 0, 0]) is None and ig.counts['waiting_pose'] == 1
    ig.on_pose([0.8001, 0, 0.9], [0, 0, 0, 1], T_NS)
    assert ig.on_velocity(T_NS, [0, 0, 0]) is not None


def test_lead_guard_bounds_against_a_direct_computation():
    from dob_control.controller.lead_guard import SETTLE_SAMPLES, LeadGuard
    g = LeadGuard(3)
    cmd, meas = np.array([1.0, 2.0, 3.0]), np.array([0.9802, 2.0, 3.001])
    lo, hi, resumed = g.bounds(0, cmd, meas, [0, 0, 0], period_s=0.002, max_lead=0.02,
                               max_speed=0.25, retry_s=1.0)
    # window [meas - 0.02, meas + 0.02] reached in one period, clipped to +-0.25 m/s
    np.testing.assert_allclose(lo, np.clip((meas - 0.02 - cmd) / 0.002, -0.25, 0.25))
    np.testing.assert_allclose(hi, np.clip((meas + 0.02 - cmd) / 0.002, -0.25, 0.25))
    assert not resumed.any()
    new = g.after(0, [0.25, 0, 0], lo, hi, cmd, meas)
    assert new.tolist() == [True, False, False] and g.direction[0] == 1
    lo, hi, _ = g.bounds(1, cmd, meas, [0.1, 0, 0], period_s=0.002, max_lead=0.02,
                         max_speed=0.25, retry_s=1.0)
    assert lo[0] == hi[0] == -0.25                 # back towards the anchor at 0.25 m/s
    _, _, resumed = g.bounds(2, cmd, meas, [-0.1, 0, 0], period_s=0.002, max_lead=0.02,
                             max_speed=0.25, retry_s=1.0)
    assert not resumed.any()                       # the command is not back at the anchor
    at_anchor = np.array([0.9802, 2.0, 3.0])
    resumed = np.zeros(3, bool)
    for k in range(SETTLE_SAMPLES):                # the robot at rest: the anchor settles
        resumed |= g.bounds(3 + k, at_anchor, meas, [-0.1, 0, 0], period_s=0.002,
                            max_lead=0.02, max_speed=0.25, retry_s=1.0)[2]
    assert resumed.tolist() == [True, False, False]          # the reference leads away


def test_at_the_emulator_s_reach_limit_the_robot_can_always_be_backed_out():
    """
    Drive the controller core against the emulator core into the +x reach limit and out.

    Realistic preset, pose 1: a reference held into the limit for 30 s, let go, then
    reversed. The emulator refuses any jump of more than max_speed T from the last command it
    accepted, and a robot held at a limit settles onto that command: the re-anchored command
    must come back to where the robot rests, or every later command is a refused jump. And
    the anchor must not follow the robot once it rests: a command that follows a creeping
    robot lets it creep on (90 mm along the stop, and 86 mm down in z, in 80 s before).
    """
    from robot_emulator.emulator import Config, Emulator
    from robot_emulator.safety import Command
    ig = _integrator(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=7.5)
    emu = Emulator(Config.from_preset('realistic', seed=1, lockstep=True))
    out = emu.outputs()
    p0 = out.position.copy()
    refused, path = [], []

    def run(n, vr):
        nonlocal out
        ig.add_reference(0, [vr, 0.0, 0.0])
        for _ in range(n):
            ig.on_pose(out.position, out.orientation, out.stamp_ns)
            a = ig.on_velocity(out.stamp_ns, out.velocity)
            v = emu.submit(Command('base_link', out.stamp_ns, a.position, a.orientation))
            refused.append(not v.ok)
            out = emu.advance(a.position if v.ok else None)
            path.append(out.position - p0)

    run(15000, 0.05)                               # 30 s: the limit is 0.298 m (6 s) away
    path_ = np.array(path)
    assert any(refused) and ig.counts['stalls'] >= 1
    assert 0.29 < path_[:, 0].max() < 0.298 + 0.002          # the reach table's +x stop
    assert np.abs(path_[:, 1:]).max() < 0.003                # no creep across it
    run(1000, 0.0)                                 # let go: the robot stays where it is
    x_rest = out.position.copy()
    run(1000, 0.0)
    assert np.abs(out.position - x_rest).max() < 5e-4
    run(1000, -0.1)                                # and it backs out along the reference
    assert out.position[0] < x_rest[0] - 0.08


@pytest.mark.parametrize('robot_hz', [250.0, 1000.0])
def test_a_robot_at_another_rate_is_held_with_an_error_naming_both_rates(robot_hz):
    """rate_hz 500 against a robot at robot_hz: each Vi T would move it at the wrong speed."""
    from dob_control.controller.status import _level_and_message
    ig = _integrator()
    step = int(1e9 / robot_hz)
    ig.add_reference(0, [0.04, 0, 0])
    p, v = np.array([0.8, 0, 0.9]), np.zeros(3)

    def robot(a, dt):            # follows the command velocity with the nominal 50 ms lag
        return p + v * dt, v + (a.vi - v) * min(1.0, dt / 0.05)
    levels, held = [], []
    for k in range(60):
        ig.on_pose(p, [0, 0, 0, 1])
        a = ig.on_velocity(k * step, v)
        p, v = robot(a, step * 1e-9)
        levels.append(_level_and_message(ig, '', ig.conditions())[0])
        if ig.rate_problem:
            held.append(a.position.copy())
    assert ig.rate_problem is not None, 'never detected'
    level, message = _level_and_message(ig, '', ig.conditions())
    assert level == 2 and f'{robot_hz:g} Hz' in message and 'rate_hz is 500 Hz' in message
    assert a.vi.tolist() == [0, 0, 0]
    n = ig.RATE_WINDOW
    assert 2 not in levels[:n] and levels[n] == 2        # decided on a full window
    assert np.ptp(held, axis=0).max() == 0              # the last command held, not re-anchored
    # then the stamps come at the controller's rate: held until the window agrees again
    last, t0 = [], 60 * step
    for k in range(1, 61):
        ig.on_pose(p, [0, 0, 0, 1])
        last.append(ig.on_velocity(t0 + k * T_NS, v))
        p, v = robot(last[-1], T_NS * 1e-9)
    assert last[0].vi.tolist() == [0, 0, 0]
    np.testing.assert_allclose(last[0].position, held[-1])   # continues from the held one
    assert ig.rate_problem is None
    assert ig.conditions() == [] and last[-1].vi[0] > 0      # commanding again
    np.testing.assert_allclose(last[-1].position[1:], [0, 0.9], atol=1e-4)


@pytest.mark.parametrize('seed', range(5))
def test_a_loaded_robot_missing_most_periods_and_jittering_is_not_held(seed):
    """
    Never a rate mismatch for a robot at rate_hz that misses most periods and jitters.

    Up to 80 % of the periods missed (the real-time emulator on a loaded machine) and a jitter
    of 3 % of T on the stamps (a driver stamping on receipt).
    """
    rng = np.random.default_rng(seed)
    ig = _integrator()
    ig.add_reference(0, [0.04, 0, 0])
    k = 0
    for _ in range(400):
        k += 1 + int(rng.geometric(0.2 + 0.6 * rng.random()) - 1)   # bursts of missed periods
        ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
        ig.on_velocity(int(k * T_NS + rng.normal(0, 0.03 * T_NS)), [0, 0, 0])
        assert ig.rate_problem is None, k


def test_a_robot_at_the_configured_rate_with_a_missed_sample_is_not_held():
    ig = _integrator()
    ig.add_reference(0, [0.04, 0, 0])
    stamps = [k * T_NS for k in range(60) if k % 7 != 3]     # one sample in 7 lost
    for s in stamps:
        ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
        a = ig.on_velocity(s, [0, 0, 0])
        assert ig.rate_problem is None, s
    assert a.vi[0] > 0
