"""The plant of docs/reference.md §1 against independent evaluations of its block diagram."""
import numpy as np
import pytest

from dob_control.control.plant import (NOMINAL_DELAY_S, PIController, RobotPlant, SingleMass,
                                       TwoMass, freqresp, inner_loop_tf)

# Reference §1: the identified polynomial at the nominal pose and its stated decomposition.
REF_NUM = [0.01125, 0.3656, 112.5]
REF_DEN = [1.0, 35.0, 1.258e4, 1.063e5]
REF_FIGURES = dict(M1=88.889, B1=222.42, M2=22.231, B2=722.47, k=2.2231e5)
S_POINTS = np.array([0.3j, 2j * np.pi * 5, 2j * np.pi * 16, 2j * np.pi * 60, -3 + 40j, 7.0])


def rd_block_diagram(fig, s):
    """Rd = Rd1 (1 + Ks Rd2) / (1 + Ks (Rd1 + Rd2)) evaluated block by block."""
    rd1 = 1 / (fig['M1'] * s + fig['B1'])
    rd2 = 1 / (fig['M2'] * s + fig['B2'])
    ks = fig['k'] / s
    return rd1 * (1 + ks * rd2) / (1 + ks * (rd1 + rd2))


def test_two_mass_tf_matches_block_diagram():
    num, den = TwoMass(**REF_FIGURES).tf()
    got = np.polyval(num, S_POINTS) / np.polyval(den, S_POINTS)
    np.testing.assert_allclose(got, rd_block_diagram(REF_FIGURES, S_POINTS), rtol=1e-12)


def test_spec_figures_give_spec_polynomial():
    """The reference's figures multiply out to its polynomial (to its printed 4 digits)."""
    num, den = TwoMass(**REF_FIGURES).tf()
    np.testing.assert_allclose(num, REF_NUM, rtol=2e-4)
    np.testing.assert_allclose(den, REF_DEN, rtol=2e-4)


def test_spec_polynomial_decomposes_to_spec_figures():
    got = TwoMass.from_tf(REF_NUM, REF_DEN)
    for name, value in REF_FIGURES.items():
        assert getattr(got, name) == pytest.approx(value, rel=2e-3), name


@pytest.mark.parametrize('figures', [
    REF_FIGURES,
    dict(M1=3.0, B1=0.5, M2=11.0, B2=40.0, k=900.0),
    dict(M1=120.0, B1=1e3, M2=0.8, B2=2.0, k=5e6),
])
def test_round_trip_figures_polynomial_figures(figures):
    num, den = TwoMass(**figures).tf()
    scale = 3.7                              # any common scaling of num and den
    back = TwoMass.from_tf(scale * num, scale * den, rtol=1e-9)
    for name, value in figures.items():
        assert getattr(back, name) == pytest.approx(value, rel=1e-9), name


def test_non_two_mass_polynomial_is_refused():
    # the s^1 coefficient is the consistency check: 10 % off is not a two-mass system
    den = np.array(REF_DEN)
    den[2] *= 1.1
    with pytest.raises(ValueError, match='not a two-mass'):
        TwoMass.from_tf(REF_NUM, den)


@pytest.mark.parametrize('num, den', [
    ([1.0, 2.0], [1.0, 3.0, 2.0]),                       # wrong orders
    ([0.01125, 0.3656, 112.5, 1.0], REF_DEN),
    ([0.01125, -0.3656, 112.5], [1.0, -35.0, 1.258e4, 1.063e5]),   # negative figures
])
def test_malformed_polynomials_are_refused(num, den):
    with pytest.raises(ValueError):
        TwoMass.from_tf(num, den)


def test_resonances_are_where_spec_says():
    dyn = TwoMass(**REF_FIGURES)
    assert dyn.anti_resonance_hz() == pytest.approx(15.9, abs=0.05)
    # Reference §1: "resonance about 17.7 Hz" -- the natural frequency of Rd's complex pole pair is
    # 17.69 Hz; the undamped sqrt(k (M1 + M2)/(M1 M2)) the code returns is 17.79 Hz.
    poles = np.roots(dyn.tf()[1])
    pair = poles[np.abs(poles.imag) > 0]
    assert np.abs(pair[0]) / (2 * np.pi) == pytest.approx(17.7, abs=0.05)
    assert dyn.resonance_hz() == pytest.approx(17.7, abs=0.15)
    zeros = np.roots(dyn.tf()[0])
    assert np.abs(zeros[0]) / (2 * np.pi) == pytest.approx(dyn.anti_resonance_hz(), rel=1e-9)


def test_stiff_spring_limit_is_the_single_mass():
    base = TwoMass(**REF_FIGURES)
    stiff = TwoMass(base.M1, base.B1, base.M2, base.B2, k=1e12)
    single = base.reduced()
    assert (single.M, single.B) == (pytest.approx(111.12), pytest.approx(944.89))
    s = S_POINTS[:4]
    np.testing.assert_allclose(freqresp(stiff.tf(), s.imag / (2 * np.pi)),
                               freqresp(single.tf(), s.imag / (2 * np.pi)), rtol=1e-5)


def test_inner_loop_matches_block_diagram_and_has_unit_dc_gain():
    pi = PIController()
    num, den = inner_loop_tf(pi, TwoMass(**REF_FIGURES))
    rc = pi.kp + pi.ki / S_POINTS
    loop = rc * rd_block_diagram(REF_FIGURES, S_POINTS)
    np.testing.assert_allclose(np.polyval(num, S_POINTS) / np.polyval(den, S_POINTS),
                               loop / (1 + loop), rtol=1e-10)
    assert np.polyval(num, 0) / np.polyval(den, 0) == pytest.approx(1.0, rel=1e-12)
    assert np.all(np.roots(den).real < 0)


def test_plant_freqresp_is_delay_times_inner_loop():
    plant = RobotPlant()
    f = np.array([0.5, 3.0, 17.0, 120.0])
    r = freqresp(plant.inner_loop(), f)
    p = plant.freqresp(f)
    np.testing.assert_allclose(np.abs(p), np.abs(r), rtol=1e-12)
    np.testing.assert_allclose(np.angle(p / r), np.angle(np.exp(-2j * np.pi * f * 0.003)),
                               atol=1e-12)
    assert plant.delay_s == NOMINAL_DELAY_S == 0.003


def test_single_mass_inner_loop_is_first_order_when_pi_zero_cancels_pole():
    """ki/kp = B/M cancels the mass pole: R = 1/((M/kp) s + 1) -- used by other tests."""
    pi, mass = PIController(2000.0, 40000.0), SingleMass(50.0, 1000.0)
    f = np.array([0.1, 2.0, 30.0])
    np.testing.assert_allclose(freqresp(inner_loop_tf(pi, mass), f),
                               1 / (2j * np.pi * f * 50.0 / 2000.0 + 1), rtol=1e-12)
