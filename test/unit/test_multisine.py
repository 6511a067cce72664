"""Schroeder multisine: flat line spectrum, low crest factor, exact position/velocity link."""
import numpy as np
import pytest

from dob_control.identification.multisine import (MultisineDesign, generate, line_spectrum,
                                                  schroeder_phases)


def test_flat_spectrum_on_the_band_and_nothing_elsewhere():
    d = MultisineDesign(rate_hz=500, period_samples=1000, f_min_hz=0.5, f_max_hz=50)
    m = generate(d)
    spec = line_spectrum(m.velocity[m.measure_slice], d.period_samples)
    lines = d.lines()
    assert lines[0] == 1 and lines[-1] == 100
    np.testing.assert_allclose(d.frequencies_hz()[[0, -1]], [0.5, 50.0])
    for row in spec:                       # every measured period is the same, flat on the band
        np.testing.assert_allclose(np.abs(row[lines]), m.line_amplitude, rtol=1e-9)
        assert np.abs(np.delete(row, lines)).max() < 1e-12 * m.line_amplitude
    np.testing.assert_allclose(spec, np.broadcast_to(spec[0], spec.shape),
                               atol=1e-12 * m.line_amplitude)


def test_crest_factor_is_low_compared_with_zero_phases():
    d = MultisineDesign(f_min_hz=0.5, f_max_hz=50)
    m = generate(d)
    assert m.crest_factor() < 2.0
    k = d.lines()
    n = np.arange(d.period_samples)
    zero_phase = np.cos(2 * np.pi * np.outer(n, k) / d.period_samples).sum(axis=1)
    assert zero_phase.max() / np.sqrt(np.mean(zero_phase ** 2)) > 5 * m.crest_factor() / 2
    assert schroeder_phases(4).tolist() == pytest.approx(
        [0, -np.pi / 2, -3 * np.pi / 2, -3 * np.pi])


def test_position_difference_is_the_velocity_and_run_ends_at_rest():
    d = MultisineDesign(amplitude=0.03, amplitude_kind='velocity')
    m = generate(d)
    pos = np.concatenate([[0.0], m.position])
    np.testing.assert_allclose(np.diff(pos) * d.rate_hz, m.velocity, atol=1e-15)
    assert m.peak_velocity() == pytest.approx(0.03)
    assert abs(m.velocity[0]) < 1e-12 and abs(m.velocity[-1]) < 1e-5
    assert len(m.velocity) == d.total_periods * d.period_samples


def test_position_amplitude_kind_bounds_the_excursion():
    d = MultisineDesign(amplitude=0.004, amplitude_kind='position')
    lo, hi = generate(d).position_range()
    assert max(abs(lo), abs(hi)) == pytest.approx(0.004)


@pytest.mark.parametrize('kwargs', [dict(f_min_hz=0), dict(f_max_hz=300), dict(amplitude=-1),
                                    dict(amplitude_kind='force'), dict(period_samples=2.5),
                                    dict(f_min_hz=0.6, f_max_hz=0.7)])
def test_bad_designs_are_refused(kwargs):
    with pytest.raises(ValueError):
        MultisineDesign(**kwargs)
