"""
Cost of the controller's loop check in ``on_set`` (`controller_params.check_loop_margin`).

Over a grid of parameter sets (the proposed model at seven ``tau_n``, the reduced model with
the paper's and the experiments' figures, the full model; ``fQ`` from 1 to 249.9 Hz; 250, 500
and 1000 Hz interfaces) it times, for each set, what a ``ros2 param set`` runs before it
answers: the whole `validate` (range checks, every model's ``Q Pn^-1``, the loop check) with
the loop check's cache emptied, and the loop check alone (`loop_margin`). Prints p50 and max
in ms of each, and how many sets the default ``min_gain_margin_db`` refuses.

Run: ``python bench/bench_loop_margin.py`` (or ``make bench``). Figures depend on the machine
and its load; numpy runs one OpenBLAS thread, as in the node (with the default thread count
the same grid took 3 to 5 times longer on a loaded 2-core machine).
"""
from __future__ import annotations

import os
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')     # as the node runs (ros/launcher.py)

import numpy as np  # noqa: E402 - after the thread count, as in the node

from dob_control.common.parameter_table import ParameterError  # noqa: E402
from dob_control.controller import params as cp  # noqa: E402

TAUS = (0.0163, 0.01875, 0.0225, 0.0265, 0.03, 0.04, 0.05)
FQS = (1.0, 5.0, 7.5, 15.0, 30.0, 45.0, 60.0, 100.0, 150.0, 249.9)
RATES = (250.0, 500.0, 1000.0)
REDUCED = (dict(kpn=2000.0, kin=40000.0, mrn=50.0, brn=750.0),
           dict(kpn=100.0, kin=400.0, mrn=2.5, brn=20.0))


def grid():
    models = [dict(nominal_model='proposed', tau_n=t) for t in TAUS]
    models += [dict(nominal_model='reduced', **r) for r in REDUCED]
    models += [dict(nominal_model='full')]
    for rate in RATES:
        for m in models:
            for fq in FQS:
                if fq < rate / 2:
                    yield dict(cp.DEFAULTS, rate_hz=rate, q_cutoff_hz=fq, **m)


def main() -> int:
    whole, alone, refused = [], [], 0
    cp.validate({})                                   # imports and the plant cache warm
    for v in grid():
        cp._loop_margin.cache_clear()
        t0 = time.perf_counter()
        try:
            cp.validate(v)
        except ParameterError:
            refused += 1
        t1 = time.perf_counter()
        cp._loop_margin.cache_clear()
        cp.loop_margin(v)
        t2 = time.perf_counter()
        whole.append(t1 - t0)
        alone.append(t2 - t1)
    whole_ms, alone_ms = 1e3 * np.array(whole), 1e3 * np.array(alone)
    print(f'{len(whole)} parameter sets, {refused} refused at min_gain_margin_db '
          f"{cp.DEFAULTS['min_gain_margin_db']:g} dB")
    print(f'validate (what on_set runs): p50 {np.median(whole_ms):.1f} ms, '
          f'max {whole_ms.max():.1f} ms')
    print(f'loop check alone:            p50 {np.median(alone_ms):.1f} ms, '
          f'max {alone_ms.max():.1f} ms')
    return 0


if __name__ == '__main__':
    sys.exit(main())
