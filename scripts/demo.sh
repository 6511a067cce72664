#!/bin/sh
# `make demo`: one slow-speed comparison end to end, over real DDS in lockstep on the
# realistic emulator: No DOB, reduced (kpn 100, kin 400, Mrn 2.5, Brn 20) and proposed
# (tau_n = Brn/kin = 0.05 s) at fQ 7.5 Hz, Vr step 0.0393 m/s along x at 2 s, 6 s each;
# then `dob-analyze steps` prints the comparison table and writes plots.
# Usage: scripts/demo.sh [OUTDIR]   (default: out) -> OUTDIR/demo/*.mcap, OUTDIR/demo/analysis/
set -u
OUT=${1:-out}/demo
here=$(dirname "$0")
sh "$here/run_step_experiments.sh" -o "$OUT" -d "${DOB_DEMO_DURATION_S:-6}" -s slow -f 7.5 \
  -m none,reduced,proposed || { echo 'demo: a run failed (logs in '"$OUT"'/logs)' >&2; exit 1; }
dob-analyze steps "$OUT"/step_slow_*.mcap --out "$OUT/analysis" || exit 1
echo "plots: $OUT/analysis/*.png"
