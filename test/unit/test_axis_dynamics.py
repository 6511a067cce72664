"""Exact discretisation of the delayed, zero-order-held loop (robot_emulator.axis_dynamics)."""
import numpy as np
import pytest
from scipy import signal

from dob_control.control.plant import NOMINAL_DELAY_S, TwoMass, inner_loop_tf
from robot_emulator.axis_dynamics import LoopDynamics, LoopFigures, split_delay
from robot_emulator.emulator import Config, Emulator

T = 0.002
NOM = TwoMass()


def nominal_figures():
    return LoopFigures.uncoupled(2000.0, 40000.0, NOM.M1, NOM.B1, NOM.M2, NOM.B2, NOM.k)


def sampled_tdr(f_hz, T=T, delay_s=NOMINAL_DELAY_S, terms=5000):
    """
    Independent reference.

    The continuous Td R driven by a ZOH input held over each period and sampled at the period
    starts, ``sum_m TdR(j w_m) (1 - exp(-j w_m T))/(j w_m T)`` with ``w_m = w + 2 pi m / T`` (the
    sampling of ``TdR * H0``).
    """
    num, den = inner_loop_tf()
    f = np.asarray(f_hz, float)[:, None]
    m = np.arange(-terms, terms + 1)[None, :]
    s = 2j * np.pi * (f + m / T)
    g = np.polyval(num, s) / np.polyval(den, s) * np.exp(-delay_s * s)
    zoh = (1 - np.exp(-s * T)) / (s * T)
    return (g * zoh).sum(axis=1)


def test_split_delay():
    assert split_delay(0.003, 0.002) == (1, pytest.approx(0.5))
    assert split_delay(0.004, 0.002) == (2, 0.0)
    assert split_delay(0.0, 0.001) == (0, 0.0)
    n, f = split_delay(0.003, 0.001)
    assert n == 3 and f == 0.0


@pytest.mark.parametrize('delay_s, substeps', [(0.003, 1), (0.003, 4), (0.0031, 2), (0.0, 2)])
def test_matches_fine_lsim_of_delayed_zoh(delay_s, substeps):
    """
    Random piecewise-constant command velocity on 3 axes vs scipy.signal.lsim of R.

    lsim on a grid 100x finer, the input shifted by the delay: agreement to rounding.
    """
    rng = np.random.default_rng(1)
    N, M = 300, 100
    vi = rng.normal(0, 0.01, (N, 3))
    loop = LoopDynamics(nominal_figures(), T, delay_s, substeps)
    v, x = [], []
    for k in range(N):
        v.append(loop.velocity.copy())
        x.append(loop.position.copy())
        loop.step(vi[k])
    v, x = np.array(v), np.array(x)
    num, den = inner_loop_tf()
    h = T / M
    d = int(round(delay_s / h))
    t = np.arange(N * M) * h
    u = np.concatenate([np.zeros((d, 3)), np.repeat(vi, M, axis=0)])[:N * M]
    # position = integral of velocity: R/s
    sysv = signal.lti(num, den)
    sysx = signal.lti(num, np.polymul(den, [1, 0]))
    for ax in range(3):
        _, yv, _ = signal.lsim(sysv, u[:, ax], t, interp=False)
        _, yx, _ = signal.lsim(sysx, u[:, ax], t, interp=False)
        assert np.max(np.abs(v[:, ax] - yv[::M])) < 1e-9 * np.max(np.abs(yv)) + 1e-12
        assert np.max(np.abs(x[:, ax] - yx[::M])) < 1e-9 * np.max(np.abs(yx)) + 1e-12


def test_frequency_response_is_exact_sampled_tdr():
    """The discrete map's response up to 40 Hz equals the sampled continuous Td R (ZOH)."""
    loop = LoopDynamics(nominal_figures(), T, NOMINAL_DELAY_S, 2)
    f = np.linspace(0.5, 40, 80)
    z = np.exp(2j * np.pi * f * T)
    C = np.zeros(15)
    C[9] = 1.0  # v1 of axis x
    n = loop.n_delay
    H = np.array([C @ np.linalg.solve(zi * np.eye(15) - loop.Phi_T,
                                      loop.G_old[:, 0] * zi ** (-n - 1)
                                      + loop.G_new[:, 0] * zi ** (-n)) for zi in z])
    ref = sampled_tdr(f)
    assert np.max(np.abs(H / ref - 1)) < 1e-4


def test_substep_error_of_held_nonlinear_forces_is_small():
    """
    Friction + cogging held over sub-steps (evaluated at each piece's start).

    Realistic figures at pose 1, x moving at 0.0393 m/s for 2 s: default 2 sub-steps (= the two
    pieces the 1.5-period delay makes anyway) and 4 against 32. Measured: 2 sub-steps 1.1e-4 m/s at
    the breakaway (0.3 % of the speed), 3.5e-5 m/s in steady motion (~3 % of the cogging ripple);
    the error is first order in the sub-step (4 sub-steps halve it).
    """
    runs = {}
    for ns in (2, 4, 32):
        cfg = Config.from_preset('linear', friction=True, cogging=True, substeps=ns)
        e = Emulator(cfg)
        p = e.outputs().position.copy()
        vs = []
        for _ in range(1000):
            p = p + np.array([0.0393 * e.T, 0, 0])
            vs.append(e.advance(p).velocity.copy())
        runs[ns] = np.array(vs)
    err = {ns: np.abs(runs[ns] - runs[32]) for ns in (2, 4)}
    ripple = np.std(runs[32][500:, 0])
    print(f'sub-step error: 2 sub-steps max {err[2].max():.3g} m/s, steady '
          f'{err[2][250:].max():.3g} m/s; 4 sub-steps max {err[4].max():.3g}; cogging ripple '
          f'std {ripple:.3g} m/s')
    assert err[2].max() < 2e-4
    assert err[2][250:].max() < 5e-5
    assert err[4].max() < 0.6 * err[2].max()
    assert ripple > 1e-4  # the effect is there


def test_rebuild_keeps_state_and_equals_fresh():
    a = LoopDynamics(nominal_figures(), T, NOMINAL_DELAY_S, 2)
    for k in range(50):
        a.step(np.array([0.01, -0.02, 0.005]) * np.sin(k / 7))
    x = a.x.copy()
    a.set_figures(nominal_figures())
    assert np.array_equal(a.x, x)
    b = LoopDynamics(nominal_figures(), T, NOMINAL_DELAY_S, 2)
    b.x, b.hist = a.x.copy(), [h.copy() for h in a.hist]
    for _ in range(20):
        a.step(np.ones(3) * 0.01)
        b.step(np.ones(3) * 0.01)
    assert np.array_equal(a.x, b.x)
