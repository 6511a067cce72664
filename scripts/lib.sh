# Shared shell functions of the experiment scripts (POSIX sh; source it, do not run it).
#
# Every node is started on its own, as `ros2 run dob_control <exe>` where the ros2 tool
# exists, else as the installed executable that `ros2 run` would resolve through the ament
# index (<prefix of dob_control>/lib/dob_control/<exe>). Each started process is recorded by
# its PID and stopped by that PID (SIGINT, then SIGKILL) when the script exits, whatever the
# reason (trap on EXIT). Traffic stays private: its own ROS_DOMAIN_ID (DOB_DOMAIN_ID to
# choose one) and discovery limited to localhost.
#
# Functions:
#   dob_setup_env                 private domain, localhost discovery, python, exe prefix
#   dob_experiment_begin          dob_setup_env, then CFG=<root>/config, OUT created and
#                                 made absolute, fail=0 n=0 (the run counters)
#   dob_experiment_end ANALYZE    log "<ok> of <n> runs ok"; if ANALYZE is 1 and no run
#                                 failed, dob-analyze steps OUT/step_*.mcap into
#                                 OUT/analysis; status 0 only when nothing failed
#   dob_start NAME LOG EXE ARGS.. start EXE in the background; its PID in $DOB_LAST_PID
#   dob_stop PID                  SIGINT, wait up to 10 s, then SIGKILL (only that PID)
#   dob_stop_all                  stop every process dob_start started (the EXIT trap)
#   dob_wait_graph T NODE... SRV  wait up to T s (wall) until every NODE is in the graph
#   dob_alive PID                 true when PID still runs
#   dob_step_run OUT NAME VR DUR CONFIG [CTL_PARAM...]
#                                 (env: DOB_PRESET emulator preset, default realistic;
#                                 DOB_SEED; DOB_EMULATOR_ARGS extra "-p name:=value" args;
#                                 DOB_STEP_TIME_S, default 2)
#                                 one lockstep step experiment -> OUT/NAME.mcap (see below)

DOB_PIDS=''

# dob_f NUMBER: the number as a ROS double literal (6 -> 6.0): a bare integer would be
# typed INTEGER and refused by a double parameter.
dob_f() { case $1 in *[.eE]*|*nan*|*inf*) printf '%s' "$1" ;; *) printf '%s.0' "$1" ;; esac; }

dob_log() { printf '%s %s\n' "$(date +%H:%M:%S)" "$*" >&2; }

dob_setup_env() {
  DOB_ROOT=$(cd "$(dirname "$0")/.." && pwd)
  DOB_PY=${DOB_PY:-python3}
  if ! "$DOB_PY" -c 'import rclpy' 2>/dev/null; then
    dob_log "error: $DOB_PY cannot import rclpy; source .venv/setup.sh (make setup) or a ROS install"
    exit 2
  fi
  export ROS_DOMAIN_ID="${DOB_DOMAIN_ID:-$(( ($$ % 150) + 30 ))}"
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  unset ROS_STATIC_PEERS
  export RCUTILS_LOGGING_BUFFERED_STREAM=0
  export PYTHONUNBUFFERED=1
  if command -v ros2 >/dev/null 2>&1; then
    DOB_RUN='ros2'
  else
    DOB_RUN=''
    DOB_PREFIX=$("$DOB_PY" -c 'from ament_index_python.packages import get_package_prefix as g; print(g("dob_control"))') || {
      dob_log 'error: dob_control is not in the ament index (AMENT_PREFIX_PATH); run make setup'
      exit 2; }
  fi
  trap 'dob_stop_all' EXIT
  trap 'exit 130' INT TERM
}

# dob_experiment_begin / dob_experiment_end: the frame of an experiment script around its
# dob_step_run calls (reads and sets OUT, CFG, fail, n).
dob_experiment_begin() {
  dob_setup_env
  CFG="$DOB_ROOT/config"
  mkdir -p "$OUT"
  OUT=$(cd "$OUT" && pwd)
  fail=0; n=0
}

dob_experiment_end() {
  dob_log "$((n - fail)) of $n runs ok; recordings in $OUT"
  if [ "$1" -eq 1 ] && [ "$fail" -eq 0 ]; then
    dob-analyze steps "$OUT"/step_*.mcap --out "$OUT/analysis" || fail=$((fail + 1))
  fi
  [ "$fail" -eq 0 ]
}

# dob_start NAME LOGFILE EXE ARGS...
dob_start() {
  _s_name=$1; _logf=$2; _exe=$3; shift 3
  if [ -n "$DOB_RUN" ]; then
    ros2 run dob_control "$_exe" "$@" >"$_logf" 2>&1 </dev/null &
  else
    "$DOB_PREFIX/lib/dob_control/$_exe" "$@" >"$_logf" 2>&1 </dev/null &
  fi
  DOB_LAST_PID=$!
  DOB_PIDS="$DOB_PIDS $DOB_LAST_PID"
  dob_log "started $_s_name (pid $DOB_LAST_PID, log $_logf)"
}

dob_alive() { kill -0 "$1" 2>/dev/null; }

dob_stop() {
  _pid=$1
  if dob_alive "$_pid"; then
    kill -INT "$_pid" 2>/dev/null
    _i=0
    while dob_alive "$_pid" && [ $_i -lt 100 ]; do sleep 0.1; _i=$((_i + 1)); done
    if dob_alive "$_pid"; then
      dob_log "pid $_pid did not stop on SIGINT: SIGKILL"
      kill -KILL "$_pid" 2>/dev/null
    fi
  fi
  wait "$_pid" 2>/dev/null
  _new=''
  for _p in $DOB_PIDS; do [ "$_p" = "$_pid" ] || _new="$_new $_p"; done
  DOB_PIDS=$_new
}

dob_stop_all() {
  for _p in $DOB_PIDS; do dob_stop "$_p"; done
}

# dob_wait_graph TIMEOUT_S /node ... [service:/srv ...]: polls the ROS graph with rclpy;
# gives up at once when one of the PIDs in $DOB_WATCH_PIDS has died.
dob_wait_graph() {
  DOB_WATCH_PIDS="${DOB_WATCH_PIDS:-}" "$DOB_PY" - "$@" <<'PY'
import os, sys, time
import rclpy
timeout = float(sys.argv[1]); wanted = sys.argv[2:]
watch = [int(p) for p in os.environ.get('DOB_WATCH_PIDS', '').split()]
def dead():
    out = []
    for p in watch:
        try:
            os.kill(p, 0)
            if open(f'/proc/{p}/stat').read().split()[2] == 'Z':
                out.append(p)
        except (OSError, IndexError):
            out.append(p)
    return out
rclpy.init()
node = rclpy.create_node('dob_script_wait')
deadline = time.monotonic() + timeout
missing = wanted
while time.monotonic() < deadline:
    names = {(ns.rstrip('/') + '/' + n) for n, ns in node.get_node_names_and_namespaces()}
    services = {s for s, _ in node.get_service_names_and_types()}
    missing = [w for w in wanted if (w[8:] not in services if w.startswith('service:')
                                     else w not in names)]
    if not missing or dead():
        break
    rclpy.spin_once(node, timeout_sec=0.05)
node.destroy_node(); rclpy.shutdown()
if dead():
    print(f'process(es) {dead()} exited before the graph was up', file=sys.stderr)
    sys.exit(1)
if missing:
    print(f'graph not up after {timeout:g} s: missing {" ".join(missing)}', file=sys.stderr)
    sys.exit(1)
PY
}

# dob_step_run OUTDIR NAME VR DURATION_S CONFIG_YAML [CONTROLLER_PARAM:=VALUE ...]
# One closed-loop step run in lockstep on the realistic emulator: robot_emulator, then
# dob_controller (--params-file CONFIG_YAML plus the overrides), then identification in step
# mode (Vr along x at DOB_STEP_TIME_S, default 2 s), which records OUTDIR/NAME.mcap and exits
# at DURATION_S of simulated time. Returns non-zero if a node failed or died.
# The controller's measurement_timeout_s is 5 s here: in lockstep simulated time stands still
# while a process is descheduled, so a wall-clock gap is no hazard, and a HOLD (which resets
# the observer) on a loaded machine would make the run depend on the machine's load.
dob_step_run() {
  _out=$1; _name=$2; _vr=$(dob_f "$3"); _dur=$(dob_f "$4"); _cfg=$5; shift 5
  _ctl_args=''
  for _a in "$@"; do _ctl_args="$_ctl_args -p ${_a%%:=*}:=$(dob_f "${_a#*:=}")"; done
  mkdir -p "$_out/logs"
  _lg="$_out/logs/$_name"
  rm -f "$_out/$_name.mcap"
  # shellcheck disable=SC2086
  dob_start robot_emulator "$_lg.emulator.log" robot_emulator --ros-args \
    -p lockstep:=true -p "preset:=${DOB_PRESET:-realistic}" -p "seed:=${DOB_SEED:-1}" \
    -p lockstep_timeout_s:=5.0 ${DOB_EMULATOR_ARGS:-}
  _emu=$DOB_LAST_PID
  # shellcheck disable=SC2086
  dob_start dob_controller "$_lg.controller.log" dob_controller --ros-args \
    --params-file "$_cfg" -p measurement_timeout_s:=5.0 $_ctl_args
  _ctl=$DOB_LAST_PID
  if ! DOB_WATCH_PIDS="$_emu $_ctl" dob_wait_graph 60 /robot_emulator /dob_controller \
       service:/dob_controller/get_parameters; then
    dob_log "FAIL $_name: graph did not come up"; dob_stop "$_ctl"; dob_stop "$_emu"
    for _f in "$_lg".*.log; do printf '== %s\n' "$_f" >&2; tail -n 5 "$_f" >&2; done
    return 1
  fi
  dob_start identification "$_lg.identification.log" identification --ros-args \
    -p experiment:=step -p step_axis:=x -p "step_velocity:=$_vr" \
    -p "step_time_s:=$(dob_f "${DOB_STEP_TIME_S:-2.0}")" -p "duration_s:=$_dur" \
    -p "output_dir:=$_out" -p "file_prefix:=$_name" -p wait_timeout_s:=60.0
  _idn=$DOB_LAST_PID
  _rc=0
  wait "$_idn" || _rc=$?
  DOB_PIDS=$(for _p in $DOB_PIDS; do [ "$_p" = "$_idn" ] || printf ' %s' "$_p"; done)
  for _p in $_ctl $_emu; do
    if ! dob_alive "$_p"; then dob_log "FAIL $_name: pid $_p died early"; _rc=1; fi
  done
  dob_stop "$_ctl"; dob_stop "$_emu"
  if [ "$_rc" -ne 0 ] || [ ! -s "$_out/$_name.mcap" ]; then
    dob_log "FAIL $_name (identification exit $_rc); logs: $_lg.*.log"
    for _f in "$_lg".*.log; do printf '== %s\n' "$_f" >&2; tail -n 5 "$_f" >&2; done
    return 1
  fi
  dob_log "ok   $_name -> $_out/$_name.mcap"
  return 0
}
