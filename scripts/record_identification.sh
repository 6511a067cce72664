#!/bin/sh
# Regenerate the example identification recordings in bags/ from the emulator, in lockstep.
#
# The emulator's `pose` is fixed at its start (read-only) and, with preset:=linear, its
# dynamics do not follow the TCP; so each pose is one emulator run, with the identification
# node told the same pose (poses:=[N]). Every process started here is stopped by its PID.
#
# Usage: scripts/record_identification.sh [OUT_DIR] [AXES] [REPS]
#   OUT_DIR  default bags/identification
#   AXES     default "x" (the full protocol is "x y z")
#   REPS     default 1 (the full protocol is 5)
# Environment: POSES (default "1 2 3 4 5 6"), PRESETS (default "linear realistic"; realistic
#   is recorded at pose 1 only, with config/identification_realistic.yaml: four experiments
#   on a drift that keeps friction one-signed; AXES applies, REPS does not),
#   IDENT_EXTRA (extra identification -p args),
#   ROS_DOMAIN_ID (default: a random one, so that nothing else on this machine joins).
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
case "${1:-}" in
  -h|--help) sed -n '2,/^set -eu/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
  -*) echo "record_identification.sh: unknown option $1 (see $0 -h)" >&2; exit 2 ;;
esac
out=${1:-$here/bags/identification}
axes=${2:-x}
reps=${3:-1}
. "$here/.venv/setup.sh"
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(python3 -c 'import random; print(random.SystemRandom().randint(1, 200))')}
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
exe() { if command -v ros2 >/dev/null 2>&1; then echo "ros2 run dob_control $1"; else echo "$1"; fi; }
mkdir -p "$out"
logs=$(mktemp -d "${TMPDIR:-/tmp}/record_identification.XXXXXX")
echo "logs in $logs"
# quoted: YAML reads a bare y as a boolean
axes_list=$(for a in $axes; do printf "'%s'," "$a"; done | sed 's/,$//')
# Design of the linear runs: 1 Hz resolution, 1..50 Hz, 0.02 m/s peak, 1 transient + 3
# measured + 1 fade-out periods (the realistic run takes its design from its config file).
design="-p period_samples:=500 -p f_min_hz:=1.0 -p f_max_hz:=50.0 -p amplitude:=0.02 -p n_periods:=3 -p settle_s:=0.5"
emu_pid=""
stop() {  # SIGINT (clean shutdown), then SIGKILL after 10 s; by PID only
  kill -INT "$1" 2>/dev/null || return 0
  i=0
  while kill -0 "$1" 2>/dev/null && [ $i -lt 50 ]; do sleep 0.2; i=$((i + 1)); done
  kill -KILL "$1" 2>/dev/null || true
  wait "$1" 2>/dev/null || true
}
cleanup() { [ -n "$emu_pid" ] && stop "$emu_pid"; emu_pid=""; }
trap cleanup EXIT INT TERM
run() {  # preset pose prefix identification-args... (POSIX sh: run_* are globals)
  run_preset=$1 run_pose=$2 run_prefix=$3
  shift 3
  run_log="$logs/identification_${run_prefix}_$run_pose.log"
  $(exe robot_emulator) --ros-args -p lockstep:=true -p preset:="$run_preset" \
      -p pose:="'$run_pose'" > "$logs/emulator_${run_prefix}_$run_pose.log" 2>&1 &
  emu_pid=$!
  # shellcheck disable=SC2086
  $(exe identification) --ros-args "$@" -p poses:="[$run_pose]" -p axes:="[$axes_list]" \
      -p output_dir:="$out" -p file_prefix:="$run_prefix" \
      ${IDENT_EXTRA:-} > "$run_log" 2>&1 || {
        echo "identification failed for $run_prefix, see $run_log" >&2; exit 1; }
  stop "$emu_pid"; emu_pid=""
  echo "recorded $run_prefix pose $run_pose"
}
presets=${PRESETS:-linear realistic}
case " $presets " in *" linear "*)
  # shellcheck disable=SC2086
  for pose in ${POSES:-1 2 3 4 5 6}; do run linear "$pose" linear $design -p repetitions:="$reps"; done ;; esac
case " $presets " in *" realistic "*)
  run realistic 1 realistic --params-file "$here/config/identification_realistic.yaml" ;; esac
ls -la "$out"
