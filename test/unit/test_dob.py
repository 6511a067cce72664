"""
The disturbance observer: continuous realisation, discretisation, run-time changes, limits.

Independent references: Q Pn^-1 and -Q evaluated from their transfer functions; the plant R
discretised exactly for the interface's zero-order hold with the (fractional) delay, closed
through `DiscreteDob.update` sample by sample, against the continuous loop of
`closed_loop.step_response`.
"""
import copy

import numpy as np
import pytest
from scipy import linalg, signal

from dob_control.control.closed_loop import step_response
from dob_control.control.dob import (DiscreteDob, _Discrete, check_observer_stable,
                                     continuous_observer)
from dob_control.control.nominal_models import FullOrder, NoDob, Proposed, QFilter, Reduced
from dob_control.control.plant import RobotPlant

MODELS = [FullOrder(), Reduced(), Proposed(0.0265), Reduced(100.0, 400.0, 2.5, 20.0)]
IDS = ['full', 'reduced', 'proposed', 'reduced-experiment']


def evaluate(tf, s):
    return np.polyval(tf[0], s) / np.polyval(tf[1], s)


class SampledPlant:
    """
    Inner loop R driven by a zero-order-held command delayed by Td, discretised exactly.

    Over [kT, (k+1)T) the robot sees u_{k-N-1} for the first ``a`` seconds and u_{k-N} after
    (Td = N T + a), plus an input disturbance held over the sample. ``output()`` is V(kT).
    """

    def __init__(self, plant=RobotPlant(), period=0.002, n_axes=1):
        A, B, C, _ = signal.tf2ss(*plant.inner_loop())
        n_del = int(np.floor(plant.delay_s / period + 1e-9))
        a = plant.delay_s - n_del * period
        self.phi = linalg.expm(A * period)
        self.g_first = linalg.expm(A * (period - a)) @ self._gamma(A, B, a)
        self.g_second = self._gamma(A, B, period - a)
        self.g_full = self._gamma(A, B, period)
        self.C = C
        self.x = np.zeros((A.shape[0], n_axes))
        self.history = [np.zeros(n_axes)] * (n_del + 2)     # u_{k-N-1}, ..., u_k

    @staticmethod
    def _gamma(A, B, tau):
        n = A.shape[0]
        em = np.zeros((n + 1, n + 1))
        em[:n, :n], em[:n, n:] = A * tau, B * tau
        return linalg.expm(em)[:n, n:]

    def output(self):
        return (self.C @ self.x)[0]

    def advance(self, u, disturbance=0.0):
        self.history = self.history[1:] + [np.asarray(u, float)]
        early, late = self.history[0], self.history[1]
        self.x = (self.phi @ self.x + self.g_first * early + self.g_second * late
                  + self.g_full * disturbance)


def run_loop(dob, plant, vr, disturbance, on_sample=None):
    """Close the loop for len(vr) samples; returns (V, Vi, d_hat) arrays (samples x axes)."""
    out_v, out_vi, out_d = [], [], []
    for k in range(len(vr)):
        if on_sample is not None:
            on_sample(k, dob)
        v = plant.output()
        vi, d = dob.update(v, vr[k])
        plant.advance(vi, disturbance[k])
        out_v.append(v.copy())
        out_vi.append(vi.copy())
        out_d.append(d.copy())
    return np.array(out_v), np.array(out_vi), np.array(out_d)


# -- the continuous observer ---------------------------------------------------------------

@pytest.mark.parametrize('model', MODELS, ids=IDS)
@pytest.mark.parametrize('fq', [2.0, 15.0, 60.0])
def test_continuous_observer_is_q_pn_inverse_and_minus_q(model, fq):
    A, B, C, D = continuous_observer(model, QFilter(fq))
    s = 2j * np.pi * np.array([0.3, 4.0, 16.0, 70.0, 200.0])
    h = np.array([(C @ np.linalg.solve(si * np.eye(len(A)) - A, B) + D)[0] for si in s])
    q = 2 * np.pi * fq / (s + 2 * np.pi * fq)
    np.testing.assert_allclose(h[:, 0], q / evaluate(model.tf(), s), rtol=1e-9)
    np.testing.assert_allclose(h[:, 1], -q, rtol=1e-9)


def discrete_freqresp(disc, f, period):
    """H(e^{j w T}) of x+ = Ad x + Bd [V, Vi], d = x[-1] + d_v V."""
    n = disc.M.shape[0]
    ad, bd = disc.M[:, :n], disc.M[:, n:]
    c = np.zeros(n)
    c[-1] = 1.0
    out = []
    for fi in f:
        z = np.exp(2j * np.pi * fi * period)
        out.append(c @ np.linalg.solve(z * np.eye(n) - ad, bd) + np.array([disc.d_v, 0.0]))
    return np.array(out)


@pytest.mark.parametrize('model', MODELS[:3], ids=IDS[:3])
def test_discrete_observer_converges_to_continuous_at_first_order(model):
    """V -> d_hat tends to Q Pn^-1 and Vi -> d_hat to -Q as the rate rises, error ~ O(T)."""
    q = QFilter(15.0)
    f = np.array([1.0, 5.0, 20.0])
    s = 2j * np.pi * f
    qc = 2 * np.pi * 15.0 / (s + 2 * np.pi * 15.0)
    target = np.column_stack([qc / evaluate(model.tf(), s), -qc])
    rates = [250.0, 500.0, 1000.0, 2000.0, 4000.0, 8000.0]
    errors = []
    for rate in rates:
        h = discrete_freqresp(_Discrete.build(model, q, 1 / rate), f, 1 / rate)
        errors.append(np.max(np.abs(h - target) / np.abs(target)))
    errors = np.array(errors)
    assert np.all(np.diff(errors) < 0), errors
    ratios = errors[:-1] / errors[1:]
    np.testing.assert_allclose(ratios[1:], 2.0, rtol=0.1)        # first order in T
    assert errors[-1] < 0.01, errors


@pytest.mark.parametrize('model', MODELS[:3], ids=IDS[:3])
def test_sampled_loop_converges_to_the_continuous_step(model):
    """The DiscreteDob in the loop with the exactly sampled plant -> closed_loop.step_response."""
    plant = RobotPlant()
    cont = step_response(plant, model, QFilter(15.0), t_end=0.4)
    errors = []
    for rate in (500.0, 1000.0, 2000.0, 4000.0):
        period = 1 / rate
        n = int(round(0.4 * rate))
        dob = DiscreteDob(model, 15.0, period, n_axes=1)
        v, _, _ = run_loop(dob, SampledPlant(plant, period), np.ones((n, 1)), np.zeros(n))
        t = np.arange(n) * period
        errors.append(np.max(np.abs(v[:, 0] - np.interp(t, cont.t, cont.v))))
    errors = np.array(errors)
    assert np.all(np.diff(errors) < 0), errors
    np.testing.assert_allclose(errors[:-1] / errors[1:], 2.0, rtol=0.25)
    assert errors[-1] < 0.01, errors


# -- run-time changes ----------------------------------------------------------------------

RATE, T = 500.0, 0.002


def disturbed_run(n, on_sample=None, dob=None, n_axes=1, scale=1.0):
    t = np.arange(n) * T
    vr = np.where(t >= 0.2, 0.05, 0.0)[:, None] * np.ones(n_axes)
    dist = (np.where(t >= 0.5, 0.02, 0.0) + 0.005 * np.sin(2 * np.pi * 2 * t))[:, None]
    dist = dist * scale * np.arange(1, n_axes + 1)
    dob = dob or DiscreteDob(NoDob(), 15.0, T, n_axes=n_axes)
    return t, run_loop(dob, SampledPlant(RobotPlant(), T, n_axes), vr, dist, on_sample), vr


SWITCHES = {
    500: dict(model=Proposed(0.0265)),          # none -> proposed (t = 1.0 s)
    750: dict(model=Reduced()),                 # proposed -> reduced
    1000: dict(model=FullOrder()),              # reduced -> full
    1150: dict(model=Proposed(0.01875)),        # full -> proposed with another tau_n
    1300: dict(model=Proposed(0.0300)),         # tau_n change
    1450: dict(q_cutoff_hz=8.0),                # fQ change
    1600: dict(model=NoDob()),                  # back to none
    1750: dict(model=Reduced(100.0, 400.0, 2.5, 20.0), q_cutoff_hz=20.0),
}


def test_switching_model_and_parameters_mid_run_does_not_kick_the_command():
    def on_sample(k, dob):
        if k in SWITCHES:
            dob.configure(**SWITCHES[k])

    t, (v, vi, d), vr = disturbed_run(2000, on_sample)
    dvi = np.abs(np.diff(vi[:, 0]))          # dvi[k - 1] = |Vi_k - Vi_{k-1}|
    for k, change in SWITCHES.items():
        normal = dvi[k - 251:k - 1].max()    # the half second before the change
        assert dvi[k - 1] <= normal + 1e-15, (k, dvi[k - 1], normal)
        if k != 500 and change.get('model') != NoDob():
            # between observers the new one takes over smoothly (from or to none the
            # estimate builds up or fades with the Q-filter by design)
            assert normal > 1e-5             # the disturbance keeps Vi moving
            assert dvi[k:k + 10].max() <= 3 * normal, (k, dvi[k:k + 10].max(), normal)
    # the observer works across the switches: 0.02 offset without DOB, rejected with it
    err = v[:, 0] - vr[:, 0]
    dist = np.where(t >= 0.5, 0.02, 0.0) + 0.005 * np.sin(2 * np.pi * 2 * t)
    window = (t > 0.8) & (t < 1.0)           # no DOB: the disturbance comes through R(0) = 1
    assert np.max(np.abs(err[window] - dist[window])) < 0.003
    for k in (750, 1000, 1150, 1450):        # well into each DOB phase
        assert abs(np.mean(err[k - 50:k])) < 0.002, k


def test_naive_restart_would_kick_the_command():
    """The check above can fail: a fresh observer at a switch jumps by d_hat."""
    def on_sample(k, dob):
        if k == 750:
            fresh = DiscreteDob(Reduced(), 15.0, T, n_axes=1)
            dob.__dict__.update(fresh.__dict__)

    _, (_, vi, d), _ = disturbed_run(800, on_sample,
                                     dob=DiscreteDob(Proposed(0.0265), 15.0, T, n_axes=1))
    dvi = np.abs(np.diff(vi[:, 0]))
    assert dvi[749] > 20 * dvi[500:748].max()


def test_axis_disable_enable_is_bumpless_and_leaves_other_axes_alone():
    wq = 2 * np.pi * 15.0

    def toggling(k, dob):
        if k == 700:
            dob.set_enabled([True, False, True])
        if k == 900:
            dob.set_enabled(True)

    make = lambda: DiscreteDob(Proposed(0.0265), 15.0, T, n_axes=3)   # noqa: E731
    _, (v, vi, d), _ = disturbed_run(1100, toggling, dob=make(), n_axes=3)
    _, (v_ref, vi_ref, d_ref), _ = disturbed_run(1100, None, dob=make(), n_axes=3)
    np.testing.assert_array_equal(vi[:, [0, 2]], vi_ref[:, [0, 2]])
    np.testing.assert_array_equal(vi[:700], vi_ref[:700])
    dvi = np.abs(np.diff(vi[:, 1]))
    for k in (700, 900):
        normal = dvi[k - 251:k - 1].max()
        assert dvi[k - 1] <= normal + 1e-15, k
    # while disabled the estimate fades with the Q-filter's time constant
    ratio = d[701:899, 1] / d[700:898, 1]
    np.testing.assert_allclose(ratio, np.exp(-wq * T), rtol=1e-9)


# -- refusals ------------------------------------------------------------------------------

def test_cutoff_at_or_above_nyquist_is_refused():
    with pytest.raises(ValueError, match='Nyquist'):
        DiscreteDob(Proposed(0.0265), 250.0, T)
    dob = DiscreteDob(Proposed(0.0265), 15.0, T)
    with pytest.raises(ValueError, match='Nyquist'):
        dob.configure(q_cutoff_hz=300.0)
    with pytest.raises(ValueError):
        dob.configure(q_cutoff_hz=-5.0)
    assert dob.q_cutoff_hz == 15.0


@pytest.mark.parametrize('bad', [Proposed(-0.01), Proposed(0.0), Reduced(kin=-4e4),
                                 Reduced(kpn=-2000.0)],
                         ids=['tau_n<0', 'tau_n=0', 'kin<0', 'kpn<0'])
def test_invalid_models_are_refused_and_change_nothing(bad):
    with pytest.raises(ValueError):
        DiscreteDob(bad, 15.0, T)
    dob, twin = (DiscreteDob(Proposed(0.0265), 15.0, T) for _ in range(2))
    for k in range(20):
        dob.update([0.01 * k] * 3, [0.02] * 3)
        twin.update([0.01 * k] * 3, [0.02] * 3)
    with pytest.raises(ValueError):
        dob.configure(bad)
    assert dob.model == Proposed(0.0265)
    for k in range(5):
        a, b = dob.update([0.1] * 3, [0.02] * 3), twin.update([0.1] * 3, [0.02] * 3)
        np.testing.assert_array_equal(a[0], b[0])


def test_unstable_q_pn_inverse_is_refused():
    with pytest.raises(ValueError, match='unstable'):
        check_observer_stable(Reduced(kin=-4e4), QFilter(15.0))
    check_observer_stable(Reduced(), QFilter(15.0))


# -- limits and reset ----------------------------------------------------------------------

def test_d_hat_clamp_has_no_windup():
    """
    Open loop, constant V: d_hat' = wQ (V - Vr).

    1 s pushing it up against the limit, then Vr above V: it must come off the limit at once (a
    wound-up state would hold it there for about five times as long as it was pushed).
    """
    dob = DiscreteDob(Proposed(0.0265), 15.0, T, n_axes=1, d_limit=0.05)
    ds = [dob.update([0.5], [0.0])[1][0] for _ in range(500)]
    assert max(np.abs(ds)) <= 0.05 + 1e-15
    assert ds[-1] == pytest.approx(0.05)
    back = [dob.update([0.5], [0.6])[1][0] for _ in range(3)]
    assert back[0] <= 0.05 and back[1] < back[0] and back[2] < back[1] < 0.05, back


def test_command_clamp_and_the_observer_sees_the_clamped_command():
    dob = DiscreteDob(Proposed(0.0265), 15.0, T, n_axes=1, vi_limit=0.1)
    free = DiscreteDob(Proposed(0.0265), 15.0, T, n_axes=1)
    for k in range(200):
        v = [0.3 * np.sin(0.05 * k)]
        vi, _ = dob.update(v, [0.5])
        free.update(v, [0.5])
        assert abs(vi[0]) <= 0.1 + 1e-15
    # with the command clamped, d_hat integrates Pn^-1 V - Vi_clamped, so it differs
    assert dob.update([0.0], [0.5])[1][0] != pytest.approx(free.update([0.0], [0.5])[1][0])


def test_reset_starts_from_zero_estimate():
    dob = DiscreteDob(Reduced(), 15.0, T, n_axes=2)
    for _ in range(100):
        dob.update([0.2, -0.1], [0.0, 0.0])
    assert np.all(np.abs(dob.update([0.2, -0.1], [0.0, 0.0])[1]) > 1e-3)
    dob.reset()
    _, d = dob.update([0.2, -0.1], [0.0, 0.0])
    np.testing.assert_allclose(d, 0.0, atol=1e-12)


def test_update_does_not_keep_references_to_inputs():
    dob = DiscreteDob(Proposed(0.0265), 15.0, T, n_axes=3)
    v = np.array([0.1, 0.2, 0.3])
    vi, d = dob.update(v, np.zeros(3))
    snapshot = copy.deepcopy((vi, d))
    v[:] = 99.0
    dob.update(np.zeros(3), np.zeros(3))
    np.testing.assert_array_equal(vi, snapshot[0])
    np.testing.assert_array_equal(d, snapshot[1])


def test_none_passes_the_reference_through():
    dob = DiscreteDob(NoDob(), 15.0, T, n_axes=3)
    for k in range(50):
        vr = np.array([0.01, -0.02, 0.03]) * k
        vi, d = dob.update(np.sin([k, k + 1.0, k + 2.0]), vr)
        np.testing.assert_array_equal(vi, vr)
        np.testing.assert_array_equal(d, 0.0)
