"""
`dob-analyze tune` and its core, checked against computations that do not share its code.

The search runs on two of the shipped linear recordings (poses 1 and 4: 4 has the least
margin of the six) with a coarse grid, to stay fast; one CLI run (in-process) writes the
files. The scripts over it refuse bad arguments: test/integration/test_tune_scripts.py.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import analyze
from dob_control.control import sampled_loop as sl
from dob_control.control.closed_loop import step_response as continuous_step
from dob_control.control.nominal_models import NoDob, Proposed, QFilter
from dob_control.control.plant import RobotPlant
from dob_control.identification import model_fit as mf
from dob_control.tuning import search as tu

ROOT = Path(__file__).resolve().parents[2]
BAGS = ROOT / 'bags' / 'identification'
TWO = [BAGS / 'linear_pose1_x_rep1.mcap', BAGS / 'linear_pose4_x_rep1.mcap']


@pytest.fixture(scope='module')
def res():
    from dob_control.identification.pipeline import IdentifyOptions, identify
    return identify(TWO, IdentifyOptions(output='velocity'))


@pytest.fixture(scope='module')
def coarse(res):
    opts = tu.TuneOptions(tau_grid_s=np.round(np.arange(0.005, 0.0801, 0.005), 6),
                          fq_grid_hz=np.geomspace(1.0, 60.0, 14), n_fine=1500)
    prep = tu.prepare(res, opts)
    return prep, tu.search(prep)


@pytest.fixture(scope='module')
def cli_out(tmp_path_factory):
    out = tmp_path_factory.mktemp('tune') / 'out'
    p = analyze.run('tune', *TWO, '--out', out, '--json', '--quiet')
    assert p.returncode == 0, p.stderr
    return out, json.loads(p.stdout)


def test_sampled_plant_is_the_fitted_sampled_response():
    R = RobotPlant().inner_loop()
    for delay in (0.003, 0.0047, 0.004):
        sp = sl.sample_plant(R, 500.0, delay)
        f = np.array([0.7, 5.0, 17.7, 60.0])
        z = np.exp(2j * np.pi * f / 500.0)
        H = [sp.C @ np.linalg.solve(zz * np.eye(sp.n) - sp.Phi, sp.Gamma0 + sp.Gamma1 / zz)
             * zz ** (-sp.m) for zz in z]
        assert np.allclose(H, mf.discrete_response(R, f, 500.0, delay), rtol=1e-9)


def test_no_dob_sampled_step_equals_the_continuous_one_at_the_samples():
    plant = RobotPlant()
    sp = sl.sample_plant(plant.inner_loop(), 500.0, plant.delay_s)
    t, v, _ = sl.step_response(sp, sl.sample_observer(NoDob(), QFilter(1.0), 500.0), 0.5)
    c = continuous_step(plant, NoDob(), QFilter(1.0), t_end=0.5)
    assert np.allclose(v, np.interp(t, c.t, c.v), atol=1e-6)


def test_proposed_observer_grid_is_the_zoh_of_the_library_observer():
    g = sl.proposed_observer_grid(np.array([[0.01], [0.05]]), np.array([3.0, 40.0]), 500.0)
    for i, tau in enumerate((0.01, 0.05)):
        for j, fq in enumerate((3.0, 40.0)):
            o = sl.sample_observer(Proposed(tau), QFilter(fq), 500.0)
            for a in ('Ao', 'Bv', 'Bi', 'Co', 'Dv'):
                assert np.allclose(getattr(g, a)[i, j], getattr(o, a)), a


def test_delay_margin_puts_a_closed_loop_pole_on_the_unit_circle():
    # independent: the return difference 1 + D_Vi + D_V P of the sampled loop, with P from
    # model_fit.discrete_response, vanishes at some frequency at the predicted delay margin
    plant = RobotPlant()
    R = plant.inner_loop()
    obs = sl.sample_observer(Proposed(0.0265), QFilter(15.0), 500.0)
    dm = sl.delay_margin(R, 500.0, plant.delay_s, obs)
    assert 0.005 < dm < 0.05
    f = np.linspace(0.5, 249.0, 200_000)
    dv, di = sl.observer_freqresp(obs, f, 500.0)

    def closest(extra):
        P = mf.discrete_response(R, f, 500.0, plant.delay_s + extra)
        return float(np.min(np.abs(1 + di + dv * P)))
    assert closest(dm) < 2e-3
    assert closest(0.0) > 0.1 and closest(0.8 * dm) > 10 * closest(dm)


def test_vectorised_search_equals_the_naive_one(res):
    opts = tu.TuneOptions(tau_grid_s=np.array([0.01, 0.03, 0.06]),
                          fq_grid_hz=np.array([2.0, 8.0, 30.0, 70.0]), n_fine=400)
    prep = tu.prepare(res, opts)
    a, b = tu.search(prep), tu.naive_search(prep)
    for k in prep.keys:
        assert np.allclose(a.spec[k], b.spec[k], rtol=1e-9)
        assert np.allclose(a.loop[k], b.loop[k], rtol=1e-9)
        cand = a.margin >= opts.margin
        assert np.array_equal(a.stable[k][cand], b.stable[k][cand])
        assert np.allclose(a.overshoot[k][cand], b.overshoot[k][cand], rtol=1e-6, atol=1e-9)
        assert np.allclose(a.atten_db[k][cand], b.atten_db[k][cand])
    assert np.array_equal(a.admissible, b.admissible)
    assert a.best_index() == b.best_index()


def _fine_margins(res, tau, fq):
    """Both small-gain readings at pose 4 against the pose-1 fit, by plain formulas."""
    f = np.geomspace(0.05, 249.9, 40_000)
    s = 2j * np.pi * f

    def td_r(fit):
        num = np.convolve([fit.kp, fit.ki], [fit.M2, fit.B2, fit.k])
        den = np.polyadd(np.array([fit.M1 * fit.M2, fit.M1 * fit.B2 + fit.M2 * fit.B1,
                                   fit.B1 * fit.B2 + fit.k * (fit.M1 + fit.M2),
                                   fit.k * (fit.B1 + fit.B2), 0.0]), num)
        return np.polyval(num, s) / np.polyval(den, s) * np.exp(-s * fit.delay_s)
    P1, P4 = td_r(res.fits[('pose1', 'x')]), td_r(res.fits[('pose4', 'x')])
    dinv = np.abs(P1 / (P4 - P1))
    Q = 2 * np.pi * fq / (s + 2 * np.pi * fq)
    G = P1 / (1 - Q + P1 * Q * (tau * s + 1))
    return float(np.min(dinv / np.abs(G))), float(np.min(dinv / np.abs(G * Q * (tau * s + 1))))


def test_chosen_point_keeps_the_margin_at_fine_resolution(res, coarse):
    prep, grid = coarse
    b = grid.best_index()
    assert b is not None
    tau, fq = grid.tau[b[0]], grid.fq[b[1]]
    spec, loop = _fine_margins(res, tau, fq)
    assert min(spec, loop) >= 0.99 * prep.opts.margin
    # and on the measured lines, with identify's own Delta^-1 and the library's check
    from dob_control.identification.pipeline import IdentifyOptions, identify
    again = identify(TWO, IdentifyOptions(output='velocity', fq_hz=float(fq), tau_n=float(tau)))
    for key in again.small_gain:
        r = again.small_gain[key]['proposed']
        assert min(r['spec'].margin, r['loop'].margin) >= prep.opts.margin
    # the admissible point with the most attenuation: a neighbour with more either fails
    # or is not on the grid
    better = grid.admissible & (grid.worst_atten_db < grid.worst_atten_db[b])
    assert not better.any()


def test_a_point_beyond_the_frontier_really_fails(res, coarse):
    prep, grid = coarse
    b = grid.best_index()
    fail = np.argwhere(~grid.admissible & (grid.margin < prep.opts.margin)
                       & (grid.margin > 0.5 * prep.opts.margin))
    assert fail.size
    i, j = fail[0]
    spec, loop = _fine_margins(res, grid.tau[i], grid.fq[j])
    lines = min(min(grid.spec[k][i, j], grid.loop[k][i, j]) for k in prep.keys)
    assert min(spec, loop, lines) < prep.opts.margin
    assert b is not None


def test_cli_writes_a_parameter_file_rcl_and_the_controller_accept(cli_out):
    out, js = cli_out
    f = out / 'dob_tuned.yaml'
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(args=['check', '--ros-args', '--params-file', str(f)], context=ctx)
    rclpy.shutdown(context=ctx)
    data = yaml.safe_load(f.read_text())
    assert list(data) == ['/**']
    values = data['/**']['ros__parameters']
    from dob_control.controller.params import validate
    cfg = validate(values)
    c = js['chosen']
    assert cfg.model.name == 'proposed' and math.isclose(cfg.model.tau_n, c['tau_n'])
    assert math.isclose(cfg.q_cutoff_hz, c['fq_hz'], rel_tol=1e-5)
    assert c['margin'] >= 2.0 and c['delay_margin_s'] >= 0.003
    assert c['per_pose_axis']['pose1 x']['step']['overshoot_pct'] <= 1.0 + 1e-9
    for name in ('tune_summary.md', 'tune.json', 'tune_margin_map.png', 'tune_step.png',
                 'tune_attenuation.png'):
        assert (out / name).stat().st_size > 0, name
    md = (out / 'tune_summary.md').read_text()
    assert 'Limited by' in md and 'config/dob_proposed.yaml' in md
    assert 'Axis y, z not measured' in md        # one axis: says what it does not cover


def test_one_pose_says_what_it_does_not_cover(tmp_path):
    out = tmp_path / 'o'
    p = analyze.run('tune', TWO[0], '--out', out, '--quiet')
    assert p.returncode == 0, p.stderr
    assert 'Only pose1 was measured' in (out / 'tune_summary.md').read_text()


def _step_recording(path):
    from geometry_msgs.msg import TwistStamped

    from dob_control.recording.writer import Recorder
    rec = Recorder(path, metadata=dict(experiment='step', step_axis='x', step_velocity=0.0393,
                                       step_time_s=0.1, duration_s=0.2))
    for k in range(100):
        m = TwistStamped()
        m.header.stamp.nanosec = k * 2_000_000
        rec.write('/robot/velocity', m, k * 2_000_000)
    rec.close()
    return path


@pytest.mark.parametrize('case', ['presets', 'step', 'truncated', 'margin0', 'margin-1',
                                  'nan'])
def test_bad_input_is_one_line_and_exit_2_and_nothing_written(tmp_path, case):
    out = tmp_path / 'out'
    args = [str(TWO[0])]
    if case == 'presets':
        args = [str(TWO[0]), str(BAGS / 'realistic_pose1_x_rep1.mcap')]
    elif case == 'step':
        args = [str(_step_recording(tmp_path / 'step.mcap'))]
    elif case == 'truncated':
        cut = tmp_path / 'cut.mcap'
        cut.write_bytes(TWO[0].read_bytes()[:int(TWO[0].stat().st_size * 0.6)])
        args = [str(cut)]
    elif case == 'margin0':
        args += ['--margin', '0']
    elif case == 'margin-1':
        args += ['--margin=-1']
    elif case == 'nan':
        args += ['--margin', 'nan']
    # every refusal comes before any work, so without --quiet too no progress line precedes
    # it; only a truncated file is found while its data are read (after 'reading 1/1')
    quiet = ['--quiet'] if case == 'truncated' else []
    p = analyze.run('tune', *args, '--out', out, *quiet)
    assert p.returncode == 2, (p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('dob-analyze tune: error:'), p.stderr
    assert not out.exists()
    words = {'presets': 'presets', 'step': 'multisine', 'truncated': 'recording',
             'margin0': '--margin', 'margin-1': '--margin', 'nan': '--margin'}[case]
    assert words in lines[0]
