"""Step metrics on responses whose characteristics are known in closed form."""
import numpy as np
import pytest
from scipy.optimize import brentq

from dob_control.control.step_metrics import first_peak, METRIC_KEYS, step_metrics


def test_first_order_exponential():
    tau = 0.02
    t = np.linspace(0, 0.5, 50001)
    m = step_metrics(t, 1 - np.exp(-t / tau), final_value=1.0)
    assert m['rise_time'] == pytest.approx(tau * np.log(9), rel=1e-5)     # ln(0.9/0.1)
    assert m['settling_time'] == pytest.approx(tau * np.log(50), rel=1e-5)
    assert m['overshoot_pct'] == 0.0
    assert m['peak'] <= 1.0
    assert set(m) == set(METRIC_KEYS)


def second_order(t, zeta, wn):
    wd = wn * np.sqrt(1 - zeta ** 2)
    return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t)
                                         + zeta / np.sqrt(1 - zeta ** 2) * np.sin(wd * t))


@pytest.mark.parametrize('zeta, wn', [(0.3, 50.0), (0.6, 120.0), (0.1, 20.0)])
def test_underdamped_second_order(zeta, wn):
    t = np.linspace(0, 12 / (zeta * wn), 200001)
    y = second_order(t, zeta, wn)
    m = step_metrics(t, y, final_value=1.0)
    wd = wn * np.sqrt(1 - zeta ** 2)
    overshoot = np.exp(-np.pi * zeta / np.sqrt(1 - zeta ** 2))
    assert m['overshoot_pct'] == pytest.approx(100 * overshoot, rel=1e-6)
    assert m['peak'] == pytest.approx(1 + overshoot, rel=1e-7)   # sampled peak
    assert m['peak_time'] == pytest.approx(np.pi / wd, abs=2 * (t[1] - t[0]))

    # rise and settling by root finding on the analytic response
    f = lambda level: (lambda x: second_order(x, zeta, wn) - level)     # noqa: E731
    t_first_peak = np.pi / wd
    t10 = brentq(f(0.1), 0, t_first_peak)
    t90 = brentq(f(0.9), 0, t_first_peak)
    assert m['rise_time'] == pytest.approx(t90 - t10, rel=1e-6)
    # last exit from the 2 % band: after the last sample outside, between it and the next
    outside = np.flatnonzero(np.abs(y - 1) > 0.02)
    i = outside[-1]
    level = 1.02 if y[i] > 1 else 0.98
    t_settle = brentq(f(level), t[i], t[i + 1])
    assert m['settling_time'] == pytest.approx(t_settle, abs=1e-7)   # linear interp.
    # the envelope bound: settling no later than when exp(-zeta wn t)/sqrt(1-z^2) = 0.02
    assert m['settling_time'] <= np.log(1 / (0.02 * np.sqrt(1 - zeta ** 2))) / (zeta * wn)


def test_scaled_negative_step_and_final_value_from_last_sample():
    t = np.linspace(0, 1, 20001)
    y = -2.5 * second_order(t, 0.4, 40.0)
    m = step_metrics(t, y)                     # final value: last sample
    ref = step_metrics(t, second_order(t, 0.4, 40.0))
    assert m['overshoot_pct'] == pytest.approx(ref['overshoot_pct'], rel=1e-9)
    assert m['rise_time'] == pytest.approx(ref['rise_time'], rel=1e-9)
    assert m['peak'] == pytest.approx(-2.5 * ref['peak'], rel=1e-9)


def test_not_settled_within_record_is_nan():
    t = np.linspace(0, 0.05, 1001)
    m = step_metrics(t, 1 - np.exp(-t / 0.02), final_value=1.0)
    assert np.isnan(m['settling_time'])


def test_zero_final_value_is_refused():
    with pytest.raises(ValueError, match='final value'):
        step_metrics([0, 1, 2], [0, 1, 0])


def test_overshoot_is_the_first_peak_not_a_later_larger_one():
    t = np.arange(0, 2.0, 1e-3)
    y = 1 - np.exp(-t / 0.01) + 0.01 * np.exp(-((t - 0.1) / 0.02) ** 2) \
        + 0.05 * np.exp(-((t - 0.8) / 0.05) ** 2) - 0.04 * np.exp(-((t - 0.5) / 0.05) ** 2)
    m = step_metrics(t, y, final_value=1.0)
    assert m['peak_time'] == pytest.approx(0.1, abs=0.02)
    assert m['overshoot_pct'] == pytest.approx(1.0, abs=0.2)
    assert first_peak(y / 1.0) == int(np.argmax(np.where(t < 0.3, y, 0)))
    assert first_peak(0.5 * y) is None                  # never reaches the final value
