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
# Environment: IDENT_EXTRA (extra identification -p args), ROS_DOMAIN_ID (default 42).
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$here/bags/identification}
axes=${2:-x}
reps=${3:-1}
. "$here/.venv/setup.sh"
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
exe() { if command -v ros2 >/dev/null 2>&1; then echo "ros2 run dob_control $1"; else echo "$1"; fi; }
mkdir -p "$out"
logs=$(mktemp -d "${TMPDIR:-/tmp}/record_identification.XXXXXX")
echo "logs in $logs"
axes_list=$(printf '%s' "$axes" | sed 's/ /,/g')
# Design: 1 Hz resolution, 1..50 Hz, 0.02 m/s peak, 1 transient + 3 measured + 1 fade-out periods.
design="-p period_samples:=500 -p f_min_hz:=1.0 -p f_max_hz:=50.0 -p amplitude:=0.02 -p n_periods:=3 -p settle_s:=0.5"
emu_pid=""
cleanup() { [ -n "$emu_pid" ] && kill -INT "$emu_pid" 2>/dev/null || true; }
trap cleanup EXIT INT TERM
run() {  # preset pose prefix
  $(exe robot_emulator) --ros-args -p lockstep:=true -p preset:="$1" -p pose:="'$2'" \
      > "$logs/emulator_$3_$2.log" 2>&1 &
  emu_pid=$!
  # shellcheck disable=SC2086
  $(exe identification) --ros-args -p poses:="[$2]" -p axes:="[$axes_list]" \
      -p repetitions:="$reps" -p output_dir:="$out" -p file_prefix:="$3" $design \
      ${IDENT_EXTRA:-} > "$logs/identification_$3_$2.log" 2>&1 || {
        echo "identification failed for $3, see $logs/identification_$3_$2.log" >&2; exit 1; }
  kill -INT "$emu_pid"; wait "$emu_pid" 2>/dev/null || true; emu_pid=""
  echo "recorded $3"
}
for pose in 1 2 3 4 5 6; do run linear "$pose" "linear"; done
run realistic 1 "realistic"
ls -la "$out"
