"""
Benchmark of the `dob-analyze tune` search against the naive one, as a ratio in one run.

The data set is bags/identification/linear_* (six poses, x axis). Both searches start from
the same `tuning.prepare` (identification and fits are shared and timed once) and evaluate
the same grid: `tuning.search` (nominal loop gains once per axis, vectorised over
``(tau_n, fQ, f)``; closed-loop eigenvalues in one batched call, only where the small-gain
margins pass) against `tuning.naive_search` (every grid point from scratch: per-point
`robust_stability.small_gain`, plant re-sampling, eigenvalues and step). The naive search
is too slow for the full grid (about a second per point on a busy 2-core machine), so both
run on the same sub-grid of ``--points`` (default 48) points, and the vectorised search is
also timed on the full grid. The two must agree on every admissible point and the choice.
Best of ``--repeat`` runs for the vectorised side.

Usage: python bench/bench_tune.py [--repeat N] [--points N] [BAG...]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dob_control.identification.pipeline import IdentifyOptions, identify  # noqa: E402
from dob_control.tuning import search as tu  # noqa: E402


def _best(fn, repeat):
    best, out = float('inf'), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('bags', nargs='*')
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--points', type=int, default=48)
    a = ap.parse_args(argv)
    bags = a.bags or sorted(str(p) for p in (ROOT / 'bags' / 'identification')
                            .glob('linear_*.mcap'))
    t0 = time.perf_counter()
    res = identify(bags, IdentifyOptions(output='velocity'))
    print(f'identification (shared): {time.perf_counter() - t0:.2f} s, {len(bags)} files')
    full = tu.TuneOptions()
    prep_full = tu.prepare(res, full)
    t_full, g_full = _best(lambda: tu.search(prep_full), a.repeat)
    n_full = g_full.admissible.size
    nt = max(2, int(round(np.sqrt(a.points * full.tau_grid_s.size / full.fq_grid_hz.size))))
    nq = max(2, a.points // nt)
    sub = tu.TuneOptions(tau_grid_s=full.tau_grid_s[np.linspace(0, full.tau_grid_s.size - 1,
                                                                nt).astype(int)],
                         fq_grid_hz=full.fq_grid_hz[np.linspace(0, full.fq_grid_hz.size - 1,
                                                                nq).astype(int)])
    prep = tu.prepare(res, sub)
    t_vec, g_vec = _best(lambda: tu.search(prep), a.repeat)
    t0 = time.perf_counter()
    g_naive = tu.naive_search(prep)
    t_naive = time.perf_counter() - t0
    n_sub = g_vec.admissible.size
    same = (np.array_equal(g_vec.admissible, g_naive.admissible)
            and g_vec.best_index() == g_naive.best_index())
    print(f'sub-grid {nt} x {nq} = {n_sub} points, {len(prep.keys)} poses/axes: vectorised '
          f'{t_vec:.3f} s, naive {t_naive:.2f} s, ratio naive/vectorised '
          f'{t_naive / t_vec:.0f}x; same admissible set and choice: {same}')
    per_point = t_naive / n_sub
    print(f'full grid {n_full} points: vectorised {t_full:.2f} s; naive extrapolated '
          f'{per_point * n_full:.0f} s ({per_point:.3f} s per point), ratio '
          f'{per_point * n_full / t_full:.0f}x')
    return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
