"""
Cost of one 3-axis DOB update (`DiscreteDob.update`) against the obvious scipy way.

Reference: per axis and per sample, two `scipy.signal.lfilter` calls with carried `zi` state on the
ZOH-discretised transfer functions of docs/reference.md §2 -- ``Q Pn^-1`` on the measured V and
``Q`` on the command Vi (``d_hat = Q Pn^-1 V - Q Vi``, ``Vi = Vr - d_hat``; the discretised Q has
no feedthrough, so ``Q Vi`` at sample k is read from its state before Vi is known). Both are run on
the same input in the same process; the outputs are compared to show that the two compute the same
thing. Prints microseconds per 3-axis update and the ratio.

Run: ``python bench/bench_dob.py`` (or ``make bench``). Figures depend on the machine and its
load; only the ratio measured in one run is meaningful.
"""
from __future__ import annotations

import sys
import time

import numpy as np
from scipy import signal

from dob_control.control import paper
from dob_control.control.dob import DiscreteDob
from dob_control.control.nominal_models import FullOrder, Proposed, QFilter, Reduced

PERIOD = 0.002          # 500 Hz interface
FQ = 15.0
N_SAMPLES = 5000
BATCH = 250
REPEATS = 3


def inputs(n):
    t = np.arange(n) * PERIOD
    v = np.column_stack([0.05 * np.sin(2 * np.pi * f * t) for f in (1.0, 2.3, 4.1)])
    vr = np.column_stack([0.04 * np.sign(np.sin(2 * np.pi * f * t)) for f in (0.5, 0.7, 0.9)])
    return v, vr


def timed_updates(obj, v, vr):
    """
    Run `obj.update` over the samples in batches; returns (best us per update, outputs).

    The best batch, not the mean: the machine is shared, and a preempted batch says nothing
    about the code.
    """
    out = np.empty_like(v)
    best = np.inf
    for start in range(0, len(v), BATCH):
        t0 = time.perf_counter()
        for k in range(start, min(start + BATCH, len(v))):
            out[k] = obj.update(v[k], vr[k])
        best = min(best, (time.perf_counter() - t0) / (min(start + BATCH, len(v)) - start))
    return 1e6 * best, out


class _DobVi:

    def __init__(self, model):
        self.dob = DiscreteDob(model, FQ, PERIOD, n_axes=3)

    def update(self, v, vr):
        return self.dob.update(v, vr)[0]


class LfilterDob:
    """The obvious implementation: two lfilter calls per axis per sample."""

    def __init__(self, model, n_axes=3):
        wq = QFilter(FQ).wq
        n_num, n_den = model.tf()
        f_num, f_den = wq * np.asarray(n_den, float), np.polymul([1.0, wq], n_num)
        self.bf, self.af, _ = signal.cont2discrete((f_num, f_den), PERIOD, method='zoh')
        self.bq, self.aq, _ = signal.cont2discrete(([wq], [1.0, wq]), PERIOD, method='zoh')
        self.bf, self.bq = np.ravel(self.bf), np.ravel(self.bq)
        self.zf = [np.zeros(len(self.af) - 1) for _ in range(n_axes)]
        self.zq = [np.zeros(len(self.aq) - 1) for _ in range(n_axes)]
        self.n_axes = n_axes

    def update(self, v, vr):
        vi = np.empty(self.n_axes)
        for i in range(self.n_axes):
            y_f, self.zf[i] = signal.lfilter(self.bf, self.af, [v[i]], zi=self.zf[i])
            q_vi = self.zq[i][0]                       # Q Vi now: no feedthrough
            d = y_f[0] - q_vi
            vi[i] = vr[i] - d
            _, self.zq[i] = signal.lfilter(self.bq, self.aq, [vi[i]], zi=self.zq[i])
        return vi


def main() -> int:
    v, vr = inputs(N_SAMPLES)
    print(f'3-axis DOB update at {1 / PERIOD:g} Hz, fQ = {FQ:g} Hz, {N_SAMPLES} samples in '
          f'batches of {BATCH}, best batch of {REPEATS} runs')
    print(f"{'model':<10}{'DiscreteDob [us]':>18}{'2x lfilter/axis [us]':>22}{'ratio':>8}"
          f"{'max |dVi|':>12}")
    worst = 0.0
    for model in (Proposed(paper.STEP_TABLE_TAU_N_S), Reduced(), FullOrder()):
        us_dob = us_ref = np.inf
        for _ in range(REPEATS):
            t, out_dob = timed_updates(_DobVi(model), v, vr)
            us_dob = min(us_dob, t)
            t, out_ref = timed_updates(LfilterDob(model), v, vr)
            us_ref = min(us_ref, t)
        diff = np.max(np.abs(out_dob - out_ref))
        worst = max(worst, us_dob)
        print(f'{model.name:<10}{us_dob:>18.2f}{us_ref:>22.2f}{us_ref / us_dob:>7.1f}x'
              f'{diff:>12.1e}')
    print(f'target: well under 20 us per 3-axis update; worst here {worst:.2f} us')
    return 0


if __name__ == '__main__':
    sys.exit(main())
