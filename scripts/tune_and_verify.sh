#!/bin/sh
# Identification -> `dob-analyze tune` -> step experiments with the tuned controller, and a
# table of predicted against measured, on the emulator in lockstep, without launch files.
#
# Usage: scripts/tune_and_verify.sh [-o OUTDIR] [-p PRESET] [-m MARGIN] [-P POSES] [-d DURATION_S]
#                                   [-i IDENT_DIR]
#   -o OUTDIR     everything goes here: ident/, tune/, step_*.mcap, analysis/, logs/ and
#                 verify.md                                            (default: out/tune_verify)
#   -p PRESET     emulator preset, linear or realistic                  (default: realistic)
#   -m MARGIN     tune --margin, a ratio, 0.1..100                        (default: 2)
#   -P POSES      poses identified with the linear preset (the realistic preset is identified
#                 at pose 1 with config/identification_realistic.yaml)     (default: "1 4")
#   -d SECONDS    simulated duration of the step runs, step at 2 s, 3..60  (default: 6)
#   -i DIR        skip the identification and tune these recordings (e.g. bags/identification,
#                 only the files of PRESET are used)
#
# 1. scripts/record_identification.sh OUTDIR/ident x 1 (PRESETS=PRESET, POSES) unless -i;
# 2. dob-analyze tune on those recordings into OUTDIR/tune (dob_tuned.yaml, plots, summary);
# 3. slow step runs (0.0393 m/s along x at pose 1): No DOB, the paper's settings
#    (config/dob_proposed.yaml: tau_n 0.05 s, fQ 7.5 Hz) and the tuned controller;
# 4. dob-analyze steps on the three runs into OUTDIR/analysis (table and plots), and
#    OUTDIR/verify.md: rise, overshoot and steady RMS error, predicted (tune.json: the
#    sampled loop at the reference pose; for RMS also the recordings' disturbances through
#    the predicted attenuation) against measured (step_recordings.run_metrics).
# Every value is checked before any process starts; every process is stopped with its
# process group, also on SIGINT / SIGTERM. Environment: DOB_DOMAIN_ID, DOB_SEED (see
# scripts/lib.sh).
# Exit status: 0 done, 1 a stage failed, 2 bad usage, 130 / 143 SIGINT / SIGTERM.
set -u
. "$(dirname "$0")/lib.sh"

OUT=out/tune_verify; PRESET=realistic; MARGIN=2; POSES_LIN='1 4'; DUR=6; IDENT=''
dob_check_long_options "$@"
while getopts ':o:p:m:P:d:i:h' opt; do
  case $opt in
    o) OUT=$OPTARG ;; p) PRESET=$OPTARG ;; m) MARGIN=$OPTARG ;; P) POSES_LIN=$OPTARG ;;
    d) DUR=$OPTARG ;; i) IDENT=$OPTARG ;;
    *) dob_common_option "$opt" ;;
  esac
done
shift $((OPTIND - 1))
dob_no_operands "$@"
dob_check_preset -p "$PRESET"
dob_check_number -m "$MARGIN" '>=' 0.1 '<=' 100
dob_check_number -d "$DUR" '>=' 3 '<=' 60 s
[ -n "$POSES_LIN" ] || dob_usage_error "-P '': no pose"
for p in $POSES_LIN; do case $p in 1|2|3|4|5|6) ;; *) dob_usage_error "-P: unknown pose '$p' (1..6)" ;; esac; done
if [ -n "$IDENT" ]; then
  [ -d "$IDENT" ] || dob_usage_error "-i $IDENT: not a folder"
  case $IDENT in /*) ;; *) IDENT=$(pwd)/$IDENT ;; esac
  set -- "$IDENT"/"$PRESET"_*.mcap
  [ -f "$1" ] || dob_usage_error "-i $IDENT: no ${PRESET}_*.mcap recordings in it"
fi
ROOT=$(cd "$(dirname "$0")/.." && pwd)
dob_experiment_begin
export DOB_PRESET=$PRESET
if [ -z "$IDENT" ]; then
  dob_log "1/4 identification ($PRESET) into $OUT/ident"
  PRESETS=$PRESET POSES=$POSES_LIN ROS_DOMAIN_ID=$ROS_DOMAIN_ID \
    dob_run_child sh "$ROOT/scripts/record_identification.sh" "$OUT/ident" x 1 ||
    { dob_log "FAIL identification"; exit 1; }
  IDENT=$OUT/ident
fi
dob_log "2/4 dob-analyze tune --margin $MARGIN"
dob_run_child dob-analyze tune "$IDENT"/"$PRESET"_*.mcap --out "$OUT/tune" --margin "$MARGIN" ||
  { dob_log "FAIL tune (see $OUT/tune/tune_summary.md)"; exit 1; }
dob_log "3/4 step runs"
for run in none paper tuned; do
  case $run in
    none) cfg=$CFG/dob_none.yaml ;; paper) cfg=$CFG/dob_proposed.yaml ;;
    tuned) cfg=$OUT/tune/dob_tuned.yaml ;;
  esac
  n=$((n + 1))
  dob_step_run "$OUT" "step_slow_$run" "$DOB_VR_SLOW" "$DUR" "$cfg" || fail=$((fail + 1))
done
[ "$fail" -eq 0 ] || { dob_log "$fail step run(s) failed"; exit 1; }
dob_log "4/4 analysis"
dob_run_child dob-analyze steps "$OUT"/step_slow_none.mcap "$OUT"/step_slow_paper.mcap \
  "$OUT"/step_slow_tuned.mcap --out "$OUT/analysis" || { dob_log "FAIL dob-analyze steps"; exit 1; }
"$DOB_PY" - "$OUT" "$PRESET" <<'PY' > "$OUT/verify.md" || { dob_log "FAIL table"; exit 1; }
import json, sys
from pathlib import Path
from dob_control.reports.step_results import load_run, run_metrics
out, preset = Path(sys.argv[1]), sys.argv[2]
tj = json.loads((out / 'tune' / 'tune.json').read_text())
def ref_entry(ev):
    return next(iter(ev['per_pose_axis'].items()))
rows = {'tuned': tj['chosen'], 'paper': next(p for p in tj['paper']
                                           if p['label'].startswith('config/dob_proposed'))}
c = tj['chosen']
print('# Tuned against the paper settings: predicted and measured')
print()
print(f"Preset {preset}, lockstep, pose 1, slow step 0.0393 m/s along x. Tuned: "
      f"{c['model']} tau_n {c['tau_n']} s, fQ {c['fq_hz']:.4g} Hz (margin {c['margin']:.3g}, "
      f"extra delay {c['delay_margin_s'] * 1e3:.2f} ms); paper: config/dob_proposed.yaml "
      '(tau_n 0.05 s, fQ 7.5 Hz).')
print()
print('| run | rise pred. [ms] | rise meas. [ms] | overshoot pred. [%] | overshoot meas. [%] | '
      'steady RMS pred. step / with recorded disturbances [mm/s] | steady RMS meas. [mm/s] |')
print('|---|---|---|---|---|---|---|')
meas = {}
for run in ('none', 'paper', 'tuned'):
    m = run_metrics(load_run(out / f'step_slow_{run}.mcap'))
    meas[run] = m
    if run in rows:
        key, e = ref_entry(rows[run])
        s = e['step']
        dr = e.get('disturbance_rms')
        pr = (f"{s['rise_time'] * 1e3:.1f}", f"{s['overshoot_pct']:.2f}",
              f"{s['rms_error'] * 1e3:.4f} / " + (f'{dr * 1e3:.3f}' if dr == dr and dr is not None else '-'))
    else:
        pr = ('-', '-', '-')
    print(f"| {run} | {pr[0]} | {m['rise_time'] * 1e3:.1f} | {pr[1]} | "
          f"{m['overshoot_pct']:.2f} | {pr[2]} | {m['rms_error'] * 1e3:.4f} |")
t, p = meas['tuned'], meas['paper']
better = t['rms_error'] < p['rms_error'] and t['overshoot_pct'] <= p['overshoot_pct'] + 0.05
print()
print(f"Tuned vs paper: steady RMS {t['rms_error'] * 1e3:.4f} vs {p['rms_error'] * 1e3:.4f} mm/s "
      f"({t['rms_error'] / p['rms_error']:.2f}x), overshoot {t['overshoot_pct']:.2f} vs "
      f"{p['overshoot_pct']:.2f} %: "
      + ('the tuned controller beats the paper settings on steady RMS at equal or lower overshoot.'
         if better else 'the tuned controller does NOT beat the paper settings on both counts.'))
PY
cat "$OUT/verify.md"
dob_experiment_end 0
