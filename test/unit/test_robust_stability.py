"""Small-gain analysis of docs/reference.md §2.2 on constructed and modelled uncertainties."""
from dataclasses import replace

import numpy as np
import pytest

from dob_control.control.closed_loop import closed_loop_freqresp
from dob_control.control.nominal_models import FullOrder, NoDob, Proposed, QFilter, Reduced
from dob_control.control.plant import RobotPlant, TwoMass, freqresp, inner_loop_tf
from dob_control.control.robust_stability import (inverse_multiplicative_uncertainty, small_gain,
                                                  small_gain_margin, uncertainty_loop_gains)
from dob_control.control.step_prediction import loop_is_stable

PLANT = RobotPlant()
F = np.logspace(-1, np.log10(250.0), 800)


def test_constructed_uncertainty_is_recovered():
    rng = np.random.default_rng(7)
    r = freqresp(PLANT.inner_loop(), F)
    delta = 0.3 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size))
    got = inverse_multiplicative_uncertainty((1 + delta) * r, r)
    np.testing.assert_allclose(got, 1 / delta, rtol=1e-9)


def test_no_uncertainty_is_infinite_inverse():
    r = freqresp(PLANT.inner_loop(), F[:5])
    assert np.all(np.isinf(inverse_multiplicative_uncertainty(r, r)))


def test_margin_on_known_curves():
    f = np.linspace(1, 100, 991)
    t = np.ones_like(f)
    d = 3.0 + (f - 40.0) ** 2 / 100                    # smallest, 3, at 40 Hz
    res = small_gain_margin(t, d, f)
    assert res.holds
    assert res.margin == pytest.approx(3.0)
    assert res.worst_hz == pytest.approx(40.0)
    assert res.margin_db == pytest.approx(20 * np.log10(3.0))
    assert not small_gain_margin(t * 4, d, f).holds


@pytest.mark.parametrize('model', [FullOrder(), Reduced(), Proposed(0.01875)],
                         ids=['full', 'reduced', 'proposed'])
def test_t_delta_is_the_return_difference_of_the_perturbed_loop(model):
    """
    With P = (1 + Delta) R the loop's denominator is the nominal one times (1 + Delta T_Delta).

    Evaluated from the two closed loops, independently of T_Delta.
    """
    q = QFilter(15.0)
    variant = replace(TwoMass(), M1=TwoMass().M1 - 6.0, M2=TwoMass().M2 + 6.0, k=1.8e5)
    r = freqresp(PLANT.inner_loop(), F)
    r_var = freqresp(inner_loop_tf(PLANT.pi, variant), F)
    delta = r_var / r - 1
    g_nom = closed_loop_freqresp(PLANT, model, q, F)
    g_var = closed_loop_freqresp(RobotPlant(PLANT.pi, variant), model, q, F)
    td = np.exp(-2j * np.pi * F * PLANT.delay_s)
    # G = Td R / den  =>  den = Td R / G
    ratio = (td * r_var / g_var) / (td * r / g_nom)
    _, t_delta = uncertainty_loop_gains(PLANT, model, q, F)
    np.testing.assert_allclose(ratio, 1 + delta * t_delta, rtol=1e-8)


def test_no_dob_has_nothing_to_destabilise():
    g, t = uncertainty_loop_gains(PLANT, NoDob(), QFilter(15.0), F)
    np.testing.assert_allclose(g, PLANT.freqresp(F))
    assert not np.any(t)


@pytest.mark.parametrize('m2_shift, k_factor', [(6.0, 0.8), (-6.0, 1.1), (4.0, 0.7)])
def test_small_gain_on_t_delta_implies_the_perturbed_loop_is_stable(m2_shift, k_factor):
    """Where the loop criterion holds, the loop with that plant must be stable (Nyquist)."""
    nominal = TwoMass()
    variant = replace(nominal, M1=nominal.M1 - m2_shift, M2=nominal.M2 + m2_shift,
                      k=nominal.k * k_factor)
    p_var = freqresp(inner_loop_tf(PLANT.pi, variant), F)
    for model in (Reduced(), Proposed(0.01875)):
        res = small_gain(PLANT, model, QFilter(15.0), p_var, F)
        assert res['loop'].holds, (model.name, res['loop'])
        assert loop_is_stable(RobotPlant(PLANT.pi, variant), model, QFilter(15.0))


def test_large_uncertainty_breaks_the_criterion():
    # a plant twice as fast as R: |Delta| ~ 1 at high frequency
    fast = replace(TwoMass(), M1=TwoMass().M1 / 2, M2=TwoMass().M2 / 2)
    p_var = freqresp(inner_loop_tf(PLANT.pi, fast), F)
    res = small_gain(PLANT, Proposed(0.01875), QFilter(30.0), p_var, F)
    assert not res['loop'].holds
    # above the Q cut-off |Q / Pn| = wQ tau_n > 1 here, so |G| reads less conservatively
    assert res['spec'].margin > res['loop'].margin
