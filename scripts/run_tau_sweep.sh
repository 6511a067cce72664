#!/bin/sh
# tau_n sweep of the proposed model at fQ 7.5 Hz, slow motion (SPEC 4), in lockstep on the
# realistic emulator; one MCAP per tau_n, plus the No DOB and reduced references.
#
# Usage: scripts/run_tau_sweep.sh [-o OUTDIR] [-d DURATION_S] [-t TAUS] [-f FQ] [-a]
#   -o OUTDIR   (default: out/tau_sweep)      -d SECONDS  simulated duration (default: 6)
#   -t TAUS     comma list of tau_n in s (default: 0.0163,0.01875,0.0225,0.0265,0.03,0.04,0.05)
#   -f FQ       Q cut-off in Hz (default: 7.5)
#   -a          then run `dob-analyze steps` into OUTDIR/analysis
# Note: the paper's experimental tau_n values (2.25..3.18) are not on the same scale as its
# analysis values (0.0163..0.0300 s); this sweep is in seconds, on SPEC's scale.
set -u
. "$(dirname "$0")/lib.sh"

OUT=out/tau_sweep; DUR=6; TAUS=0.0163,0.01875,0.0225,0.0265,0.03,0.04,0.05; FQ=7.5; ANALYZE=0
while getopts 'o:d:t:f:ah' opt; do
  case $opt in
    o) OUT=$OPTARG ;; d) DUR=$OPTARG ;; t) TAUS=$OPTARG ;; f) FQ=$OPTARG ;; a) ANALYZE=1 ;;
    h) sed -n '2,12p' "$0"; exit 0 ;;
    *) echo "usage: $0 [-o OUTDIR] [-d DURATION_S] [-t TAUS] [-f FQ] [-a]" >&2; exit 2 ;;
  esac
done
dob_experiment_begin
dob_step_run "$OUT" step_slow_none 0.0393 "$DUR" "$CFG/dob_none.yaml" "q_cutoff_hz:=$FQ" || fail=$((fail + 1))
dob_step_run "$OUT" "step_slow_reduced_fq$FQ" 0.0393 "$DUR" "$CFG/dob_reduced.yaml" "q_cutoff_hz:=$FQ" || fail=$((fail + 1))
n=2
for tau in $(echo "$TAUS" | tr ',' ' '); do
  n=$((n + 1))
  dob_step_run "$OUT" "step_slow_proposed_tau${tau}_fq$FQ" 0.0393 "$DUR" \
    "$CFG/dob_proposed.yaml" "q_cutoff_hz:=$FQ" "tau_n:=$tau" || fail=$((fail + 1))
done
dob_experiment_end "$ANALYZE"
