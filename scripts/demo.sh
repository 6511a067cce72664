#!/bin/sh
# `make demo`: one slow-speed comparison end to end, over real DDS in lockstep on the
# realistic emulator: No DOB, reduced (kpn 100, kin 400, Mrn 2.5, Brn 20) and proposed
# (tau_n = Brn/kin = 0.05 s) at fQ 7.5 Hz, Vr step 0.0393 m/s along x at 2 s, 6 s each;
# then `dob-analyze steps` prints the comparison table and writes plots.
# Usage: scripts/demo.sh [-h] [OUTDIR]   (default: out) -> OUTDIR/demo/*.mcap,
#   OUTDIR/demo/analysis/, logs in OUTDIR/demo/logs/
# Environment: DOB_DEMO_DURATION_S (simulated seconds per run, default 6).
# Exit status: 0 done, 1 a run or the analysis failed, 2 bad usage, 130 / 143 SIGINT /
# SIGTERM (every node started is stopped first).
set -u
here=$(dirname "$0")
. "$here/lib.sh"
dob_check_long_options "$@"
case ${1:-} in
  -h) dob_usage; exit 0 ;;
  --) shift ;;
  -*) dob_usage_error "unknown option $1" ;;
esac
[ $# -le 1 ] || dob_usage_error "unexpected argument '$2' (one OUTDIR at most)"
# the checks run_step_experiments.sh makes of its environment, made before anything starts
dob_check_step_time
DUR=${DOB_DEMO_DURATION_S:-6}
dob_check_number DOB_DEMO_DURATION_S "$DUR" '>' "$STEP_T" '<=' 3600 s
dob_check_preset DOB_PRESET "${DOB_PRESET:-realistic}"
dob_check_domain
OUT=${1-out}
dob_prepare_out OUTDIR
OUT=$OUT/demo
dob_prepare_out OUTDIR/demo
dob_setup_env
# The child script is a background job (SIGINT ignored there): a signal here reaches it as
# SIGTERM, and it stops its nodes within its own bounded wait, shorter than this one.
# shellcheck disable=SC2034  # read by dob_stop_pids in lib.sh
DOB_STOP_WAIT_S=30
if ! dob_run_child sh "$here/run_step_experiments.sh" -o "$OUT" -d "$DUR" -s slow -f 7.5 \
     -m none,reduced,proposed; then
  case $DOB_STATUS in 2|130|143) exit "$DOB_STATUS" ;; esac   # it said why in one line
  echo 'demo: a run failed (logs in '"$OUT"'/logs)' >&2; exit 1
fi
dob_run_child dob-analyze steps "$OUT"/step_slow_*.mcap --out "$OUT/analysis" || exit 1
echo "plots: $OUT/analysis/*.png"
