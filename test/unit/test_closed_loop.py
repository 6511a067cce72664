"""
The closed loop of docs/reference.md §2.1 against separately derived computations.

- frequency response: G = Td R / (1 - Q + Td R Q Pn^-1) evaluated block by block;
- time domain: an independent state-space loop (R, a Pade approximant of the delay, Q Pn^-1
  and Q realised from their own transfer functions) simulated with scipy.signal.lsim;
- the 'none' loop is R's step delayed by 3 ms;
- for a first-order inner loop the first two delay intervals of the DOB loop are analytic.
"""
from math import factorial

import numpy as np
import pytest
from scipy import signal

from dob_control.control.closed_loop import closed_loop_freqresp, step_response
from dob_control.control.nominal_models import FullOrder, NoDob, Proposed, QFilter, Reduced
from dob_control.control.plant import PIController, RobotPlant, SingleMass, TwoMass
from dob_control.control.step_metrics import step_metrics

PLANT = RobotPlant()
MODELS = [FullOrder(), Reduced(), Proposed(0.0265)]


def evaluate(tf, s):
    return np.polyval(tf[0], s) / np.polyval(tf[1], s)


def r_block_diagram(s, pi=PIController(), dyn=TwoMass()):
    rd1, rd2, ks = 1 / (dyn.M1 * s + dyn.B1), 1 / (dyn.M2 * s + dyn.B2), dyn.k / s
    loop = (pi.kp + pi.ki / s) * rd1 * (1 + ks * rd2) / (1 + ks * (rd1 + rd2))
    return loop / (1 + loop)


@pytest.mark.parametrize('model', MODELS + [NoDob()], ids=lambda m: m.name)
@pytest.mark.parametrize('fq', [1.0, 15.0, 30.0])
def test_freqresp_matches_direct_evaluation(model, fq):
    f = np.logspace(-1, 2.5, 60)
    s = 2j * np.pi * f
    p = np.exp(-0.003 * s) * r_block_diagram(s)
    if model.name == 'none':
        expected = p
    else:
        q = 2 * np.pi * fq / (s + 2 * np.pi * fq)
        expected = p / (1 - q + p * q / evaluate(model.tf(), s))
    np.testing.assert_allclose(closed_loop_freqresp(PLANT, model, QFilter(fq), f), expected,
                               rtol=1e-10)


def test_none_is_the_inner_loop_step_delayed_by_3_ms():
    resp = step_response(PLANT, NoDob(), QFilter(15.0), t_end=0.6)
    n = int(round(0.003 / (resp.t[1] - resp.t[0])))
    _, y_r = signal.step(signal.lti(*PLANT.inner_loop()), T=resp.t)
    y = np.concatenate([np.zeros(n), y_r[:-n]])          # R's step, 3 ms later
    np.testing.assert_allclose(resp.v, y, atol=1e-9)
    assert np.all(resp.v[resp.t < 0.003 - 1e-12] == 0.0)


def pade_ss(delay, order):
    """
    State-space of the [order-1/order] Pade approximant of exp(-delay s).

    Strictly proper, so a step in does not come straight out as the [n/n] approximant's
    (-1)^n jump would. Coefficients of [m/n] in p = delay s: num_k = (m+n-k)! m! / ((m+n)!
    k! (m-k)!) (-p)^k, den_k the same with n and +p; realised in p for conditioning, then
    rescaled to time.
    """
    n, m = order, order - 1

    def coeffs(deg, sign):
        return np.array([factorial(m + n - k) * factorial(deg)
                         / (factorial(m + n) * factorial(k) * factorial(deg - k)) * sign ** k
                         for k in range(deg + 1)])[::-1]
    A, B, C, D = signal.tf2ss(coeffs(m, -1.0), coeffs(n, 1.0))
    return A / delay, B / delay, C, D


def independent_loop(model, fq, pade_order, delay=0.003):
    """Close the loop Vr -> V from separately realised blocks (no dob_control realisation)."""
    ar, br, cr, _ = signal.tf2ss(*PLANT.inner_loop())           # V = R w
    ap, bp, cp, dp = pade_ss(delay, pade_order)                 # w = Td Vi
    wq = 2 * np.pi * fq
    n_num, n_den = model.tf()                                   # F = Q Pn^-1 (biproper)
    a1, b1, c1, d1 = signal.tf2ss(wq * np.asarray(n_den, float),
                                  np.polymul([1.0, wq], n_num))
    a2, b2, c2, _ = signal.tf2ss([wq], [1.0, wq])               # Q
    # Vi = r - d_hat,  d_hat = F V - Q Vi  =>  Vi = r - c1 x1 - d1 V + c2 x2
    nr, npd, n1, n2 = len(ar), len(ap), len(a1), len(a2)
    idx = np.cumsum([0, nr, npd, n1, n2])
    sl = [slice(idx[i], idx[i + 1]) for i in range(4)]
    n = idx[-1]
    vi_x = np.zeros((1, n))                  # Vi = vi_x x + r
    vi_x[:, sl[0]] = -d1 * cr
    vi_x[:, sl[2]] = -c1
    vi_x[:, sl[3]] = c2
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    A[sl[1], :] += bp @ vi_x
    B[sl[1]] += bp
    A[sl[0], sl[1]] += br @ cp               # w = cp xp + dp Vi
    A[sl[0], :] += br @ (dp * vi_x)
    B[sl[0]] += br * dp
    A[sl[0], sl[0]] += ar
    A[sl[1], sl[1]] += ap
    A[sl[2], sl[0]] += b1 @ cr
    A[sl[2], sl[2]] += a1
    A[sl[3], :] += b2 @ vi_x
    B[sl[3]] += b2
    A[sl[3], sl[3]] += a2
    C = np.zeros((1, n))
    C[:, sl[0]] = cr
    return signal.StateSpace(A, B, C, np.zeros((1, 1)))


@pytest.mark.parametrize('model', MODELS, ids=lambda m: m.name)
@pytest.mark.parametrize('fq', [5.0, 15.0, 30.0])
def test_step_matches_pade_simulation(model, fq):
    """
    Away from the delayed edge the two agree to the simulation grid's own accuracy.

    A Pade approximant only smooths a jump (error ~1/order there). The metrics agree too.
    """
    resp = step_response(PLANT, model, QFilter(fq), t_end=0.6)
    t, exact = resp.t[::10], resp.v[::10]
    late = t >= 0.02
    edge_errors = []
    for order in (2, 4, 8):
        _, y, _ = signal.lsim(independent_loop(model, fq, order), np.ones_like(t), t)
        edge_errors.append(np.max(np.abs(y - exact)))
    assert edge_errors[2] < edge_errors[1] < edge_errors[0]
    np.testing.assert_allclose(y[late], exact[late], atol=1e-6)
    mine, ref = step_metrics(t, exact, 1.0), step_metrics(t, y, 1.0)
    for key, tol in (('rise_time', 1e-6), ('settling_time', 1e-6), ('overshoot_pct', 1e-4),
                     ('peak_time', 1e-9)):
        assert mine[key] == pytest.approx(ref[key], abs=tol), key


def first_order_plant(tau=0.025):
    """kp/M = 1/tau and ki/kp = B/M: the PI zero cancels the mass pole, R = 1/(tau s + 1)."""
    kp = 2000.0
    mass = kp * tau
    return RobotPlant(PIController(kp, kp * 20.0), SingleMass(mass, 20.0 * mass), 0.003)


def test_first_order_plant_without_dob_is_a_delayed_exponential():
    tau = 0.025
    resp = step_response(first_order_plant(tau), NoDob(), QFilter(15.0), t_end=0.3)
    expected = np.where(resp.t >= 0.003, 1 - np.exp(-(resp.t - 0.003) / tau), 0.0)
    np.testing.assert_allclose(resp.v, expected, atol=1e-9)


@pytest.mark.parametrize('model', [Proposed(0.025), Proposed(0.04), Reduced()],
                         ids=['proposed-exact', 'proposed-mismatched', 'reduced'])
def test_first_two_delay_intervals_are_analytic(model):
    """
    Before V comes back (t < Td), d_hat = Q/(1 - Q) (0 - Vr) = -wQ t, so Vi = 1 + wQ t.

    V on [Td, 2 Td) is R driven by that ramp: with R = 1/(tau s + 1) and t' = t - Td,
    V = (1 - e^(-t'/tau)) + wQ (t' - tau (1 - e^(-t'/tau))), whatever the model.
    """
    tau, td, fq = 0.025, 0.003, 15.0
    wq = 2 * np.pi * fq
    resp = step_response(first_order_plant(tau), model, QFilter(fq), t_end=0.006)
    first = resp.t < td - 1e-12
    np.testing.assert_allclose(resp.vi[first], 1 + wq * resp.t[first], rtol=1e-9)
    second = (resp.t >= td) & (resp.t < 2 * td - 1e-12)
    tp = resp.t[second] - td
    decay = 1 - np.exp(-tp / tau)
    np.testing.assert_allclose(resp.v[second], decay + wq * (tp - tau * decay), atol=1e-9)
    assert np.all(resp.v[first] == 0.0)


def test_step_response_refuses_grid_that_does_not_divide_the_delay():
    with pytest.raises(ValueError, match='whole'):
        step_response(PLANT, Proposed(0.0265), QFilter(15.0), dt=7e-5)
