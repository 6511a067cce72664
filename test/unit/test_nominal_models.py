"""The nominal models and the Q-filter of docs/reference.md §2, against direct evaluations."""
import numpy as np
import pytest

from dob_control.control.nominal_models import (MODEL_NAMES, TAU_N_USABLE_RANGE_S, FullOrder,
                                                NoDob, Proposed, QFilter, Reduced, inverse_split,
                                                make_model, tau_n_from_reduced, tau_n_range_hz)
from dob_control.control.plant import PIController, TwoMass, freqresp, inner_loop_tf

S = np.array([0.2j, 2j * np.pi * 4, 2j * np.pi * 15, 2j * np.pi * 90, -5 + 30j])


def evaluate(tf, s):
    return np.polyval(tf[0], s) / np.polyval(tf[1], s)


def test_tau_n_is_brn_over_kin():
    assert tau_n_from_reduced(750.0, 40000.0) == pytest.approx(0.01875, rel=1e-15)
    assert Reduced().tau_n() == pytest.approx(0.01875, rel=1e-15)
    with pytest.raises(ValueError):
        tau_n_from_reduced(750.0, 0.0)


def test_reduced_model_is_pi_around_single_mass():
    """(kpn s + kin)/(Mrn s^2 + (kpn + Brn) s + kin) = Rcn Rdn / (1 + Rcn Rdn)."""
    kpn, kin, mrn, brn = 2000.0, 40000.0, 50.0, 750.0
    loop = (kpn + kin / S) / (mrn * S + brn)
    np.testing.assert_allclose(evaluate(Reduced(kpn, kin, mrn, brn).tf(), S),
                               loop / (1 + loop), rtol=1e-12)


def test_proposed_matches_reduced_to_first_order_at_low_frequency():
    """Pn(s) = 1 - tau_n s + O(s^2) for both when tau_n = Brn/kin."""
    red = Reduced()
    prop = Proposed(red.tau_n())
    s = 1e-4j
    for model in (red, prop):
        slope = (evaluate(model.tf(), s) - 1) / s
        assert slope.real == pytest.approx(-0.01875, rel=1e-3)


@pytest.mark.parametrize('model', [FullOrder(), Reduced(), Proposed(0.0265)])
def test_every_model_has_unit_dc_gain_and_relative_degree_one(model):
    num, den = model.tf()
    assert evaluate((num, den), 0.0) == pytest.approx(1.0, rel=1e-12)
    assert len(np.trim_zeros(den, 'f')) - len(np.trim_zeros(num, 'f')) == 1


def test_full_model_is_the_inner_loop():
    full = FullOrder(PIController(), TwoMass())
    np.testing.assert_allclose(evaluate(full.tf(), S),
                               evaluate(inner_loop_tf(PIController(), TwoMass()), S),
                               rtol=1e-12)


@pytest.mark.parametrize('model', [FullOrder(), Reduced(), Proposed(0.0265),
                                   Reduced(100.0, 400.0, 2.5, 20.0)])
def test_inverse_split_reassembles_the_inverse(model):
    c1, c0, h = inverse_split(model)
    np.testing.assert_allclose(c1 * S + c0 + evaluate(h, S), 1 / evaluate(model.tf(), S),
                               rtol=1e-9)


def test_inverse_split_of_proposed_is_exact():
    c1, c0, (h_num, _) = inverse_split(Proposed(0.0265))
    assert (c1, c0) == (pytest.approx(0.0265), pytest.approx(1.0))
    assert not np.any(h_num)


def test_qfilter():
    q = QFilter(15.0)
    assert q.wq == pytest.approx(2 * np.pi * 15.0)
    h = freqresp(q.tf(), [0.0, 15.0, 1500.0])
    assert h[0] == pytest.approx(1.0)
    assert abs(h[1]) == pytest.approx(2 ** -0.5, rel=1e-12)
    assert np.angle(h[1]) == pytest.approx(-np.pi / 4, rel=1e-12)
    assert abs(h[2]) == pytest.approx(0.01, rel=1e-3)


@pytest.mark.parametrize('bad', [0.0, -1.0, float('nan'), float('inf')])
def test_qfilter_refuses_bad_cutoff(bad):
    with pytest.raises(ValueError, match='positive'):
        QFilter(bad)


def test_make_model():
    assert isinstance(make_model('none'), NoDob)
    assert make_model('proposed', tau_n=0.02).tau_n == 0.02
    assert make_model('reduced', kpn=1, kin=2, mrn=3, brn=4) == Reduced(1, 2, 3, 4)
    assert [make_model(n).name for n in MODEL_NAMES] == list(MODEL_NAMES)
    with pytest.raises(ValueError, match='unknown nominal model'):
        make_model('fancy')


def test_tau_n_range_in_hz_is_the_stated_band():
    assert TAU_N_USABLE_RANGE_S == (0.0163, 0.0300)
    hi, lo = tau_n_range_hz()
    assert hi == pytest.approx(9.8, abs=0.05)
    assert lo == pytest.approx(5.3, abs=0.05)
