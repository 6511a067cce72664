"""
Fit of Td R and of the reduced model on responses of an independent simulation.

The simulation is sampled-data; the emulator-based acceptance is in test_identification_*.py.
"""
import numpy as np
import pytest

from dob_control.control.plant import PIController, TwoMass, inner_loop_tf
from dob_control.identification.model_fit import (SamplingModel, discrete_response, fit_reduced,
                                                  fit_two_mass, relative_errors)
from dob_control.identification.multisine import MultisineDesign
from test_fr_estimation import measured

POSE = SamplingModel(500.0, 0, 'pose')


@pytest.mark.parametrize('dyn,delay', [
    (TwoMass(), 0.003),
    (TwoMass(120.0, 300.0, 15.0, 500.0, 3.0e5), 0.0045),      # other figures are followed
    (TwoMass(70.0, 150.0, 30.0, 900.0, 1.5e5), 0.002),
])
def test_noise_free_fit_recovers_every_figure(dyn, delay):
    fr = measured(dyn=dyn, delay_s=delay)
    fit = fit_two_mass(fr.f_hz, fr.H, fr.std, sampling=POSE)
    err = relative_errors(fit, dict(delay_s=delay, M1=dyn.M1, B1=dyn.B1, M2=dyn.M2,
                                    B2=dyn.B2, k=dyn.k))
    assert max(abs(e) for e in err.values()) < 1e-3, err
    assert fit.kp == 2000.0 and fit.ki == 40000.0


def test_noisy_fit_is_within_a_few_percent():
    fr = measured(noise=2e-4)
    fit = fit_two_mass(fr.f_hz, fr.H, fr.std, sampling=POSE)
    err = relative_errors(fit, dict(delay_s=0.003, **TwoMass().__dict__))
    assert max(abs(e) for e in err.values()) < 0.02, err


def test_latency_samples_add_to_the_delay():
    tf = inner_loop_tf(PIController(), TwoMass())
    f = np.array([1.0, 10.0, 40.0])
    np.testing.assert_allclose(discrete_response(tf, f, 500, 0.003, 1, 'pose'),
                               discrete_response(tf, f, 500, 0.005, 0, 'pose'))


def test_reduced_fit_tends_to_the_stiff_spring_limit_at_low_frequency():
    fr = measured()
    red = fit_reduced(fr.f_hz, fr.H, fr.std, sampling=POSE, delay_s=0.003, band_hz=2.0)
    dyn = TwoMass()
    assert red.Mrn == pytest.approx(dyn.M1 + dyn.M2, rel=0.03)
    assert red.Brn == pytest.approx(dyn.B1 + dyn.B2, rel=0.03)
    assert red.tau_n == pytest.approx(red.Brn / 40000.0)


def test_standard_errors_match_the_scatter_of_independent_fits():
    """
    The reported standard error of each figure against the spread of 12 noisy fits.

    The 12 runs (10 periods each) differ only in their noise. Linearised, with the measured noise
    taken as exact weights, it reads low (0.6-0.7 of the scatter here: weights estimated from few
    periods over-trust some lines); B1 is the worst figure.
    """
    truth = dict(delay_s=0.003, **TwoMass().__dict__)
    design = MultisineDesign(n_periods=10)
    fits = []
    for seed in range(12):
        fr = measured(design, noise=2e-3, seed=seed)
        fits.append(fit_two_mass(fr.f_hz, fr.H, fr.std, sampling=POSE))
    for name in truth:
        values = np.array([getattr(f, name) for f in fits])
        ratio = np.median([f.std_errors[name] for f in fits]) / values.std(ddof=1)
        assert 0.5 < ratio < 1.5, (name, ratio)
    rel = {n: np.median([f.std_errors[n] / getattr(f, n) for f in fits]) for n in truth}
    assert max(rel, key=rel.get) == 'B1', rel


def test_standard_error_of_an_undetermined_parameter_is_infinite():
    """Two parameters that only enter as their sum: neither is determined, the sum is."""
    from dob_control.identification.model_fit import standard_errors
    J = np.array([[1.0, 1.0, 0.0], [2.0, 2.0, 1.0], [3.0, 3.0, -1.0], [1.0, 1.0, 2.0]])
    r = np.array([0.1, -0.1, 0.05, 0.0])
    se = standard_errors(J, r)
    assert np.isinf(se[0]) and np.isinf(se[1]) and np.isfinite(se[2])
    full = standard_errors(J[:, 1:], r)            # drop one: the rest is determined
    assert np.all(np.isfinite(full))
    s2 = r @ r / (4 - 2)
    np.testing.assert_allclose(full, np.sqrt(s2 * np.diag(np.linalg.inv(J[:, 1:].T @ J[:, 1:]))))
