"""
Step-response characteristics (docs/reference.md §2.1): rise, settling, overshoot, peak.

Crossing times are interpolated linearly between samples. Definitions (final value ``yf``,
initial value 0):

- ``rise_time``: from the first crossing of 10 % of ``yf`` to the first crossing of 90 %, s;
- ``settling_time``: last time the response is outside ``yf +- 2 %``, s;
- ``overshoot_pct``: ``100 (peak - yf)/yf`` when the peak exceeds ``yf``, else 0, %;
- ``peak``: the largest value, in units of the response (unitless for a unit step);
- ``peak_time``: the time of the largest value, s.
"""
from __future__ import annotations

import numpy as np

METRIC_KEYS = ('rise_time', 'settling_time', 'overshoot_pct', 'peak', 'peak_time')


def step_metrics(t, y, final_value: float | None = None, settle_band: float = 0.02) -> dict:
    """
    Characteristics of the sampled step response ``y(t)``.

    Parameters
    ----------
    t, y : array_like
        Times (s) and response samples, starting before or at the step.
    final_value : float, optional
        Steady-state value; the last sample when not given.
    settle_band : float
        Relative half-width of the settling band (0.02 for 2 %).

    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    yf = float(y[-1] if final_value is None else final_value)
    if yf == 0:
        raise ValueError('final value is zero: no step to characterise')
    ys = y / yf
    t10, t90 = _first_crossing(t, ys, 0.1), _first_crossing(t, ys, 0.9)
    outside = np.flatnonzero(np.abs(ys - 1) > settle_band)
    if outside.size == 0:
        settling = float(t[0])
    elif outside[-1] == len(t) - 1:
        settling = float('nan')        # not settled within the record
    else:
        i = outside[-1]
        level = 1 + settle_band * np.sign(ys[i] - 1)
        settling = _interp_crossing(t, ys, i, level)
    i_peak = int(np.argmax(ys))
    peak = float(ys[i_peak])
    return {
        'rise_time': t90 - t10,
        'settling_time': settling,
        'overshoot_pct': max(0.0, 100 * (peak - 1)),
        'peak': peak * yf,
        'peak_time': float(t[i_peak]),
    }


def _first_crossing(t, y, level: float) -> float:
    above = np.flatnonzero(y >= level)
    if above.size == 0:
        return float('nan')
    i = above[0]
    return float(t[0]) if i == 0 else _interp_crossing(t, y, i - 1, level)


def _interp_crossing(t, y, i: int, level: float) -> float:
    """Time between samples i and i+1 where the straight line through them meets `level`."""
    y0, y1 = y[i], y[i + 1]
    frac = 0.0 if y1 == y0 else (level - y0) / (y1 - y0)
    return float(t[i] + np.clip(frac, 0, 1) * (t[i + 1] - t[i]))
