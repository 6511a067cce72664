"""
FRF estimation from periodic data.

Exact on a noise-free sampled system, noise estimate consistent with the scatter, averaging with
inverse-variance weights.

`simulate_sampled` is an independent reference: the continuous loop on a grid 12x finer than
the interface period (scipy's zero-order-hold discretisation, delay a whole number of fine
steps), so it shares nothing with `model_fit.discrete_response` but the plant's transfer
function.
"""
import numpy as np
import pytest
from scipy import signal

from dob_control.control.plant import PIController, TwoMass, freqresp, inner_loop_tf
from dob_control.identification.fr_estimation import FrequencyResponse, average, estimate_frf
from dob_control.identification.model_fit import discrete_response
from dob_control.identification.multisine import MultisineDesign, generate


def simulate_sampled(u, rate_hz, dyn=TwoMass(), pi=PIController(), delay_s=0.003, sub=12,
                     noise=0.0, seed=0):
    """
    u[k] held over [kT, (k+1)T) -> delay -> R -> (v(t_k), x(t_k)), plus white noise.

    The noise is ``noise`` m/s on v and ``noise * T`` m on x.
    """
    T = 1.0 / rate_hz
    A, B, C, _ = signal.tf2ss(*inner_loop_tf(pi, dyn))
    n = A.shape[0]
    Aa = np.block([[A, np.zeros((n, 1))], [C, np.zeros((1, 1))]])
    Ba = np.vstack([B, [[0.0]]])
    Ad, Bd, *_ = signal.cont2discrete((Aa, Ba, np.eye(n + 1), np.zeros((n + 1, 1))), T / sub)
    d = int(round(delay_s / (T / sub)))
    assert abs(d * T / sub - delay_s) < 1e-12, 'delay must be a whole number of fine steps'
    uf = np.concatenate([np.zeros(d), np.repeat(u, sub)])[:len(u) * sub]
    x = np.zeros(n + 1)
    v, p = np.empty(len(u)), np.empty(len(u))
    for i, ui in enumerate(uf):
        if i % sub == 0:
            v[i // sub], p[i // sub] = (C @ x[:n])[0], x[n]
        x = Ad @ x + Bd[:, 0] * ui
    rng = np.random.default_rng(seed)
    return v + noise * rng.standard_normal(len(u)), p + noise * T * rng.standard_normal(len(u))


def measured(design=MultisineDesign(), output='pose', **kw):
    m = generate(design)
    v, p = simulate_sampled(m.velocity, design.rate_hz, **kw)
    y = v if output == 'velocity' else np.diff(np.concatenate([[0.0], p])) * design.rate_hz
    sl = m.measure_slice
    return estimate_frf(m.velocity[sl], y[sl], design.period_samples, design.lines(),
                        design.rate_hz)


@pytest.mark.parametrize('output', ['velocity', 'pose'])
def test_noise_free_response_is_the_exact_sampled_data_response(output):
    fr = measured(output=output)
    tf = inner_loop_tf(PIController(), TwoMass())
    exact = discrete_response(tf, fr.f_hz, 500.0, 0.003, 0, output)
    assert np.max(np.abs(fr.H / exact - 1)) < 2e-4
    # and visibly not the continuous response: the hold matters
    assert np.max(np.abs(fr.H / freqresp(tf, fr.f_hz, 0.003) - 1)) > 0.05


def test_noise_estimate_matches_the_scatter_of_independent_runs():
    d = MultisineDesign(n_periods=6)
    runs = [measured(d, noise=5e-4, seed=s) for s in range(12)]
    H = np.array([r.H for r in runs])
    scatter = np.abs(H - H.mean(axis=0)).std(axis=0) * np.sqrt(2)   # per-run std, complex
    predicted = np.sqrt(np.mean([r.std ** 2 for r in runs], axis=0))
    ratio = np.median(predicted / np.sqrt(np.mean(np.abs(H - H.mean(axis=0)) ** 2, axis=0)
                                          * 12 / 11))
    assert 0.7 < ratio < 1.4, ratio
    assert np.all(scatter > 0)


def test_average_weights_by_variance_and_checks_lines():
    f = np.array([1.0, 2.0])
    a = FrequencyResponse(f, np.array([1.0, 1.0]), np.array([0.1, 0.1]), 3)
    b = FrequencyResponse(f, np.array([2.0, 2.0]), np.array([0.2, 0.2]), 3)
    m = average([a, b])
    np.testing.assert_allclose(m.H.real, (1 / 0.01 + 2 / 0.04) / (1 / 0.01 + 1 / 0.04))
    assert m.n_periods == 6 and np.all(m.std < 0.1)
    with pytest.raises(ValueError, match='same frequency lines'):
        average([a, FrequencyResponse(f * 2, a.H, a.std, 3)])


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match='lengths differ'):
        estimate_frf(np.ones(10), np.ones(11), 5, [1], 500.0)
    with pytest.raises(ValueError, match='whole period'):
        estimate_frf(np.ones(3), np.ones(3), 5, [1], 500.0)
