"""
Cost of one full `dob-analyze predict` computation (four models) against a plain simulation.

`step_table(15 Hz, tau_n 0.0265)` -- the stability check, the exact-delay simulation
(block "method of steps", `closed_loop.step_response`) with horizon control, and the
metrics -- against the obvious way to get the same table: the delay-free loop discretised
on the same 20 us grid (`scipy.signal.cont2discrete`, ZOH), stepped one sample at a time in
Python with a ring buffer for the 3 ms delay, over the same 1 s horizon, then the same
metrics. Both run in the same process; the table difference is printed to show they agree
(to the ZOH grid's O(dt) accuracy).

Then the figure the paper states for its slow-step experiment and no test asserts: the
steady RMS velocity error of the proposed DOB against No DOB (the paper: about 1/5), on the
realistic emulator, pose 1, seed 1, the step of 0.0393 m/s at 2 s, 6 s in all: the run of
test/integration/test_step_experiments.py, stepped in-process (test/stepped_cell.py; that
test shows the DDS run of the proposed model gives the same samples).

Run: ``python bench/bench_step.py`` (or ``make bench``).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from scipy import signal

from dob_control.control import paper
from dob_control.control.closed_loop import _loop_system
from dob_control.control.nominal_models import MODEL_NAMES, QFilter
from dob_control.control.step_metrics import METRIC_KEYS, step_metrics
from dob_control.control.step_prediction import AnalysisSetup, step_table

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))   # stepped_cell

FQ = paper.STEP_TABLE_TABULATED_FQ_HZ
DT = 2e-5
T_END = 1.0
REPEATS = 3


def plain_step(setup: AnalysisSetup, name: str) -> dict:
    plant, q = setup.plant(), QFilter(FQ)
    A, B, C, D = _loop_system(plant, setup.model(name), q)
    ad, bd, cd, dd, _ = signal.cont2discrete((A, B, C, D), DT, method='zoh')
    n_delay = int(round(plant.delay_s / DT))
    n = int(round(T_END / DT)) + 1
    x = np.zeros(ad.shape[0])
    buffer = np.zeros(n_delay)              # Vi of the last n_delay samples
    v = np.empty(n)
    for k in range(n):
        w = buffer[k % n_delay]             # Vi from n_delay samples ago
        u = np.array([w, 1.0])
        y = cd @ x + dd @ u
        v[k] = y[0]
        buffer[k % n_delay] = y[1]
        x = ad @ x + bd @ u
    m = step_metrics(np.arange(n) * DT, v, final_value=1.0)
    if m['peak'] <= 1 + 1e-9:
        m.update(overshoot_pct=0.0, peak=1.0, peak_time=None)
    return m


def best(fn, repeats):
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return min(times), result


def paper_ratio() -> None:
    """Print the proposed/No-DOB steady RMS error ratio of the slow step against the paper's."""
    from dob_control.reports.step_results import run_metrics
    from stepped_cell import stepped_run
    rms = {m: run_metrics(stepped_run(m))['rms_error'] for m in ('none', 'proposed')}
    print('slow step, realistic emulator (seed 1), fQ 7.5 Hz: steady RMS error '
          f"No DOB {rms['none'] * 1e3:.3f} mm/s, proposed {rms['proposed'] * 1e3:.3f} mm/s; "
          f"proposed/No DOB {rms['proposed'] / rms['none']:.2f} (the paper: about 1/5 = 0.20)")


def main() -> int:
    setup = AnalysisSetup(tau_n=paper.STEP_TABLE_TAU_N_S)
    t_fast, table = best(lambda: step_table(FQ, setup), REPEATS)
    t_plain, plain = best(lambda: {n: plain_step(setup, n) for n in MODEL_NAMES}, 1)
    print(f'dob-analyze predict, fQ = {FQ:g} Hz, tau_n = {setup.tau_n:g} s, four models')
    print(f'  step_table (exact delay, block propagation): {t_fast * 1e3:8.1f} ms '
          f'(best of {REPEATS})')
    print(f'  per-sample scipy/numpy loop, {DT * 1e6:g} us grid, {T_END:g} s: '
          f'{t_plain * 1e3:8.1f} ms')
    print(f'  ratio: {t_plain / t_fast:.1f}x')
    worst = dict.fromkeys(METRIC_KEYS, 0.0)
    for name in MODEL_NAMES:
        for k in METRIC_KEYS:
            a, b = table[name][k], plain[name][k]
            if a is not None and b is not None:
                worst[k] = max(worst[k], abs(a - b))
    print('  largest table difference: '
          + ', '.join(f'{k} {v:.1e}' for k, v in worst.items()))
    paper_ratio()
    return 0


if __name__ == '__main__':
    sys.exit(main())
