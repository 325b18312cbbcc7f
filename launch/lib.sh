# Process supervision shared by the launch scripts (sourced, not run).
#
# A script calls, in order:
#   sa_setup                      set-up (idempotent) and the environment (scripts/env.sh)
#   sa_parse_common ARGS...       --network, --view, --view-port P, --run-dir DIR, --params FILE,
#                                 --timeout S, --grace S
#   sa_begin NAME                 run dir, ROS domain, traps; NAME prefixes the messages
#   sa_start NAME CMD...          one process in its own session, log in $SA_RUN_DIR/NAME.log
#   sa_wait_topics NAME TOPIC...  until NAME's topics have publishers (fails if NAME dies)
#   sa_supervise [MAIN]           until Ctrl-C, a process dying, or MAIN finishing
# and every process started is stopped on exit whatever happened: SIGINT to its process group
# (by pid), SIGKILL for those still alive after the grace period.
#
# Why each process gets `setsid env --default-signal=INT`: a non-interactive bash starts
# background jobs with SIGINT ignored, so a node would never see our SIGINT; and its own
# session keeps a terminal's Ctrl-C from reaching the nodes behind our back, so the script
# alone decides the order of shutdown.

# A script started with SIGINT ignored (a background job of a non-interactive shell, some CI
# runners and test harnesses) could never trap Ctrl-C: bash cannot trap a signal ignored at
# entry. Re-run the script once with SIGINT and SIGTERM at their defaults. (`source lib.sh`
# without arguments keeps the script's own "$@".)
if [ -z "${SA_SIGNALS_RESET:-}" ]; then
  export SA_SIGNALS_RESET=1
  exec env --default-signal=INT,TERM bash "$0" "$@"
fi

SA_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SA_NAME="${SA_NAME:-launch}"
SA_NAMES=()
SA_PIDS=()
SA_RC=()            # exit code per process, once known ('' while running)
SA_INTERRUPTED=''
SA_STOPPED=0
SA_DOMAIN_LOCK=''
SA_NETWORK=0
SA_VIEW=0           # --view: the live Foxglove view (viewer node) on localhost
SA_VIEW_PORT=8765
SA_RUN_DIR=''
SA_EXTRA_PARAMS=()
SA_TIMEOUT="${SA_TIMEOUT:-60}"
SA_GRACE="${SA_GRACE:-10}"
SA_REST=()          # arguments sa_parse_common did not consume

sa_say() { printf '[%s] %s\n' "$SA_NAME" "$*" >&2; }
sa_die() { sa_say "error: $*"; exit 2; }

sa_setup() {
  "$SA_ROOT/scripts/setup.sh" >&2
  # shellcheck disable=SC1091
  source "$SA_ROOT/scripts/env.sh"
}

# Options every launch script takes; the rest is left in SA_REST.
sa_parse_common() {
  SA_REST=()
  while [ $# -gt 0 ]; do
    case "$1" in
      --network) SA_NETWORK=1 ;;
      --view) SA_VIEW=1 ;;
      --view-port) [ $# -ge 2 ] || sa_die "--view-port needs a TCP port"
                   [[ "$2" =~ ^[0-9]+$ ]] && [ "$2" -ge 1 ] && [ "$2" -le 65535 ] \
                     || sa_die "--view-port: '$2' is not a TCP port (1..65535)"
                   SA_VIEW=1; SA_VIEW_PORT="$2"; shift ;;
      --run-dir) [ $# -ge 2 ] || sa_die "--run-dir needs a directory"; SA_RUN_DIR="$2"; shift ;;
      --params) [ $# -ge 2 ] || sa_die "--params needs a parameter file"
                [ -f "$2" ] || sa_die "--params: no such file: $2"
                SA_EXTRA_PARAMS+=(--params-file "$(cd "$(dirname "$2")" && pwd)/$(basename "$2")"); shift ;;
      --timeout) [ $# -ge 2 ] || sa_die "--timeout needs seconds"; SA_TIMEOUT="$2"; shift ;;
      --grace) [ $# -ge 2 ] || sa_die "--grace needs seconds"; SA_GRACE="$2"; shift ;;
      *) SA_REST+=("$1") ;;
    esac
    shift
  done
}

# A ROS domain nobody else on this host uses: claimed with a lock directory (atomic mkdir)
# that names our pid, so a lock left by a killed script is taken over.
sa_pick_domain() {
  if [ -n "${ROS_DOMAIN_ID:-}" ]; then
    sa_say "ROS_DOMAIN_ID=$ROS_DOMAIN_ID (from the environment)"
    return
  fi
  local base="${TMPDIR:-/tmp}/softarm-ros-domain" id try owner
  for try in $(seq 1 200); do
    id=$(( RANDOM % 100 + 1 ))
    if mkdir "$base-$id" 2>/dev/null; then
      echo $$ > "$base-$id/pid"
      SA_DOMAIN_LOCK="$base-$id"
      export ROS_DOMAIN_ID=$id
      sa_say "ROS_DOMAIN_ID=$id (fresh)"
      return
    fi
    owner="$(cat "$base-$id/pid" 2>/dev/null || true)"
    if [ -n "$owner" ] && ! kill -0 "$owner" 2>/dev/null; then
      rm -rf "$base-$id"   # stale: its script is gone; retry this id on a later draw
    fi
  done
  sa_die "no free ROS domain id in 1..100 (locks under $base-*)"
}

# --network: the shipped Fast DDS profile for several hosts (config/fastdds_network.xml:
# shared memory within this host, UDP on every interface), unless the user chose a profile.
# The nodes' own default (config/fastdds.xml) binds UDP to 127.0.0.1 and reaches no other host.
sa_network_profile() {
  local addrs
  if [ "${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}" != rmw_fastrtps_cpp ]; then
    sa_say "--network: RMW_IMPLEMENTATION=$RMW_IMPLEMENTATION: its own transport settings apply"
    return
  fi
  if [ -n "${FASTDDS_DEFAULT_PROFILES_FILE:-}" ]; then
    sa_say "--network: Fast DDS profile $FASTDDS_DEFAULT_PROFILES_FILE (from the environment)"
    return
  fi
  export FASTDDS_DEFAULT_PROFILES_FILE="$SA_ROOT/config/fastdds_network.xml"
  addrs="$(ip -o -4 addr show 2>/dev/null | awk '{printf "%s%s %s", sep, $2, $4; sep=", "}')"
  sa_say "--network: Fast DDS profile config/fastdds_network.xml: shared memory within this" \
         "host, UDP on every interface (${addrs:-see ip addr})"
}

sa_begin() {
  SA_NAME="$1"
  if [ -z "$SA_RUN_DIR" ]; then
    SA_RUN_DIR="$SA_ROOT/runs/$(date -u +%Y%m%dT%H%M%SZ)"
    [ -e "$SA_RUN_DIR" ] && SA_RUN_DIR="$SA_RUN_DIR-$$"
  fi
  mkdir -p "$SA_RUN_DIR"
  SA_RUN_DIR="$(cd "$SA_RUN_DIR" && pwd)"
  if [ "$SA_NETWORK" = 1 ]; then
    export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
    sa_network_profile
    sa_say "WARNING: --network: DDS discovery on the subnet; anyone on it can command the arm"
  else
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  fi
  trap 'SA_INTERRUPTED=INT' INT
  trap 'SA_INTERRUPTED=TERM' TERM
  trap 'sa_exit_cleanup' EXIT
  sa_pick_domain
  # shared memory that crashed or killed nodes left in RAM (softarm_control.ros.shared_memory)
  local stale
  if stale="$(softarm shm-clean --quiet 2>&1)"; then [ -z "$stale" ] || sa_say "$stale"
  else sa_say "warning: softarm shm-clean failed: $stale"; fi
  sa_say "logs in $SA_RUN_DIR"
}

sa_index() {  # index of process NAME in SA_NAMES, or nothing
  local i
  for i in "${!SA_NAMES[@]}"; do
    [ "${SA_NAMES[$i]}" = "$1" ] && { echo "$i"; return 0; }
  done
  return 1
}

sa_start() {
  local name="$1"; shift
  sa_index "$name" >/dev/null && sa_die "process $name started twice"
  local log="$SA_RUN_DIR/$name.log"
  printf '+ %s\n' "$*" >> "$log"     # appended: a restarted process keeps its history
  if [ "${SA_TEE:-0}" = 1 ]; then   # also show its output (the main process of a script)
    setsid env --default-signal=INT SOFTARM_EXIT_WITH_PARENT=1 "$@" > >(tee -a "$log" >&2) 2>&1 </dev/null &
  else
    setsid env --default-signal=INT SOFTARM_EXIT_WITH_PARENT=1 "$@" >>"$log" 2>&1 </dev/null &
  fi
  SA_NAMES+=("$name")
  SA_PIDS+=("$!")
  SA_RC+=('')
  sa_say "started $name (pid $!)"
  # Apart, not at once: twice in long test runs a node started together with the others was
  # alive but never discovered by any DDS participant (its own participant, it seems, lost
  # the race for a participant id); half a second between starts keeps them apart.
  sleep "${SA_START_GAP:-0.5}"
}

sa_log_tail() {  # last lines of NAME's log, indented
  local log="$SA_RUN_DIR/$1.log"
  [ -f "$log" ] && tail -n "${2:-15}" "$log" | sed 's/^/    | /' >&2
  return 0
}

sa_report_failure() {  # NAME WHAT
  sa_say "FAILED: $1 $2; its log: $SA_RUN_DIR/$1.log"
  sa_log_tail "$1"
}

# Reap process i if it has exited; prints nothing, sets SA_RC[i]. Returns 0 if it has.
sa_reap() {
  local i="$1" pid="${SA_PIDS[$1]}" state rc
  [ -n "${SA_RC[$i]}" ] && return 0
  # Builtins only: a child here (it was awk) shares the script's process group, so the
  # Ctrl-C meant for the script killed it too, its failure read as "gone", and `wait` then
  # blocked on a live node that never got the SIGINT (a hang under load). The state is the
  # field after "(comm)"; comm has no spaces for our executables.
  # Gone only when its /proc entry is: a read that fails (interrupted, or it exited between
  # the test and the read) leaves the state unknown, to be looked at again.
  state=''
  if [ -e "/proc/$pid/stat" ]; then
    { read -r state < "/proc/$pid/stat"; } 2>/dev/null && { state="${state##*) }"; state="${state%% *}"; }
  else
    state=gone
  fi
  if [ "$state" = Z ] || [ "$state" = gone ]; then
    rc=0; wait "$pid" 2>/dev/null || rc=$?
    SA_RC[$i]="$rc"
    return 0
  fi
  return 1
}

sa_wait_topics() {  # NAME TOPIC...
  local name="$1"; shift
  local i; i="$(sa_index "$name")" || sa_die "unknown process $name"
  # SA_WAIT_TRIES: looks, each a new participant (sa_wait_nodes has had one already)
  local rc try tries="${SA_WAIT_TRIES:-2}"
  for try in $(seq 1 "$tries"); do
    rc=0
    softarm wait-topics "$@" --timeout "$SA_TIMEOUT" --pid "${SA_PIDS[$i]}" --quiet \
      2>>"$SA_RUN_DIR/wait-topics.log" || rc=$?
    [ -n "$SA_INTERRUPTED" ] && return 130
    [ "$rc" = 1 ] && [ "$try" -lt "$tries" ] || break
    # Alive, yet its topics unseen: once in a long test run a DDS participant did not
    # discover a live node here. Ask once more with a new participant before giving up.
    sa_say "$name: not seen publishing $* within $SA_TIMEOUT s; $(tail -n 2 \
      "$SA_RUN_DIR/wait-topics.log" | head -n 1 | sed 's/^wait-topics: //'); asking again"
  done
  case "$rc" in
    0) sa_say "$name is up ($*)"; return 0 ;;
    3) sa_reap "$i" || true
       sa_report_failure "$name" "exited (code ${SA_RC[$i]:-?}) before its topics came up" ;;
    *) sa_report_failure "$name" "did not publish $(tail -n 1 "$SA_RUN_DIR/wait-topics.log" \
         | sed 's/.*for: //') within $SA_TIMEOUT s" ;;
  esac
  return 1
}

# Until a signal, a process dying, or MAIN (a process name) exiting. Returns the exit code
# the script should end with: 0 if MAIN succeeded, MAIN's code if it failed, 1 if another
# process died, 130/143 on SIGINT/SIGTERM.
sa_supervise() {
  local main="${1:-}" i rc
  while :; do
    if [ -n "$SA_INTERRUPTED" ]; then
      sa_say "got SIG$SA_INTERRUPTED: stopping"
      [ "$SA_INTERRUPTED" = INT ] && return 130
      return 143
    fi
    for i in "${!SA_PIDS[@]}"; do
      if sa_reap "$i"; then
        rc="${SA_RC[$i]}"
        if [ "${SA_NAMES[$i]}" = "$main" ]; then
          [ "$rc" = 0 ] && return 0
          sa_report_failure "$main" "exited with code $rc"
          return "$rc"
        fi
        sa_report_failure "${SA_NAMES[$i]}" "exited with code $rc (pid ${SA_PIDS[$i]})"
        return 1
      fi
    done
    sa_nap
  done
}

# Half a second between looks. A foreground sleep: a trapped SIGINT/SIGTERM is handled as
# soon as it ends (at most 0.5 s later), and exited children stay unreaped for sa_reap (a
# `wait -n` here would reap them and race with the signal).
sa_nap() {
  sleep 0.5
}

# SIGINT to process group PID, then SIGCONT: a stopped process (SIGSTOP, a debugger,
# Ctrl-Z) handles the SIGINT only once continued, as bash does for its stopped jobs;
# without it, it would sit out the whole grace period before its SIGKILL.
sa_interrupt() {  # PID
  kill -INT -- "-$1" 2>/dev/null || true
  kill -CONT -- "-$1" 2>/dev/null || true
}

sa_stop_all() {
  [ "$SA_STOPPED" = 1 ] && return 0
  SA_STOPPED=1
  local i pid deadline alive
  # Stop in reverse order of start: controllers before the arm they command.
  for (( i=${#SA_PIDS[@]}-1; i>=0; i-- )); do
    sa_reap "$i" && continue
    sa_interrupt "${SA_PIDS[$i]}"
  done
  deadline=$(( SECONDS + SA_GRACE ))
  while :; do
    alive=()
    for i in "${!SA_PIDS[@]}"; do
      sa_reap "$i" || alive+=("$i")
    done
    [ ${#alive[@]} -eq 0 ] && break
    if [ $SECONDS -ge $deadline ]; then
      for i in "${alive[@]}"; do
        sa_say "${SA_NAMES[$i]} (pid ${SA_PIDS[$i]}) ignored SIGINT for $SA_GRACE s: SIGKILL"
        kill -KILL -- "-${SA_PIDS[$i]}" 2>/dev/null || true
      done
      for i in "${alive[@]}"; do
        wait "${SA_PIDS[$i]}" 2>/dev/null || true
        SA_RC[$i]=137
      done
      break
    fi
    sleep 0.1
  done
  [ ${#SA_PIDS[@]} -gt 0 ] && sa_say "stopped ${#SA_PIDS[@]} process(es); logs in $SA_RUN_DIR"
  return 0
}

# Stop one process NAME (SIGINT, SIGKILL after the grace period) and forget it, so that it
# can be started again under the same name.
sa_stop_one() {  # NAME
  local i pid deadline
  i="$(sa_index "$1")" || sa_die "unknown process $1"
  pid="${SA_PIDS[$i]}"
  if ! sa_reap "$i"; then
    sa_interrupt "$pid"
    deadline=$(( SECONDS + SA_GRACE ))
    until sa_reap "$i"; do
      if [ $SECONDS -ge $deadline ]; then
        sa_say "$1 (pid $pid) ignored SIGINT for $SA_GRACE s: SIGKILL"
        kill -KILL -- "-$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
        break
      fi
      sleep 0.1
    done
  fi
  unset 'SA_NAMES[i]' 'SA_PIDS[i]' 'SA_RC[i]'
  SA_NAMES=("${SA_NAMES[@]}"); SA_PIDS=("${SA_PIDS[@]}"); SA_RC=("${SA_RC[@]}")
  sa_say "stopped $1 (pid $pid)"
}

sa_exit_cleanup() {
  local rc=$?
  trap - INT TERM
  sa_stop_all
  [ -n "$SA_DOMAIN_LOCK" ] && rm -rf "$SA_DOMAIN_LOCK"
  exit "$rc"
}

# --- the graph -----------------------------------------------------------------------------

# Topics a node must publish before it counts as up (patterns allowed, see wait-topics).
sa_node_topics() {  # NODE ARM
  case "$1" in
    softarm_sim) echo "joint_states clock sim/hand sim/target" ;;
    servo_bridge) echo "joint_states diagnostics" ;;
    camera|camera_*) echo "camera/*/image_raw" ;;
    target_detector) echo "camera/*/hand_px camera/*/target_px" ;;
    sofm_controller) echo "motor_command" ;;
    cerebellar_corrector)  # the arm's command topic (softarm_core.arms decides); hardware: softarm
      python -c 'import sys; from softarm_msgs.names import command_topic; print(command_topic(sys.argv[1]))' \
        "$([ "$2" = hardware ] && echo softarm || echo "$2")" ;;
    *) echo "" ;;
  esac
}

# Start NODE of ARM with the arm's parameter file (then --params files, then KEY=VALUE
# overrides for this node). The simulator keeps wall time (it is the clock); every other node
# follows sim time unless SA_SIM_TIME=0 (real hardware).
# Overrides go through a generated parameter file (kept in the run dir, so a run's settings
# can be read back): a later file's node section wins over the earlier files. (A plain `-p
# key:=value` would too, through declare_config; rclpy alone lets the file's node section
# shadow it.) VALUE is written as YAML (quote strings that could read as numbers).
sa_start_node() {  # NODE ARM [KEY=VALUE...]
  sa_start_named "$1" "$@"
}

# The same for executable EXE running as node NAME (`-r __node:=NAME`, its own parameter
# section and log), e.g. one `camera` process per camera.
sa_start_named() {  # NAME EXE ARM [KEY=VALUE...]
  local node="$1" exe="$2" arm="$3"; shift 3
  local sim_time=true kv own=() remap=()
  [ "$node" != "$exe" ] && remap=(-r "__node:=$node")
  [ "$exe" = softarm_sim ] && sim_time=false
  [ "${SA_SIM_TIME:-1}" = 0 ] && sim_time=false
  if [ $# -gt 0 ]; then
    mkdir -p "$SA_RUN_DIR/params"
    own=(--params-file "$SA_RUN_DIR/params/$node.yaml")
    { printf '%s:\n  ros__parameters:\n' "$node"
      for kv in "$@"; do
        [ "${kv#*=}" != "$kv" ] || sa_die "override '$kv' for $node is not KEY=VALUE"
        printf '    %s: %s\n' "${kv%%=*}" "${kv#*=}"
      done; } > "$SA_RUN_DIR/params/$node.yaml"
  fi
  sa_start "$node" "$exe" --ros-args ${remap[@]+"${remap[@]}"} \
    --params-file "$SA_ROOT/config/$arm.yaml" \
    ${SA_EXTRA_PARAMS[@]+"${SA_EXTRA_PARAMS[@]}"} ${own[@]+"${own[@]}"} -p "use_sim_time:=$sim_time"
}

# Until NODE's topics (sa_node_topics) are up; reports and returns 1 if not.
sa_wait_node() {  # NODE ARM
  local topics
  topics="$(sa_node_topics "$1" "$2")"
  [ -z "$topics" ] && return 0
  # shellcheck disable=SC2086
  sa_wait_topics "$1" $topics
}

# Until the topics of every NODE of ARM are up (sa_node_topics): one wait-topics for all of
# them, one DDS participant and one discovery (one after the other, each node's wait was a
# process and a discovery of its own: 8 s of the planar demo's start). If that does not
# succeed, node by node with one more look each (sa_wait_topics), which names the node that
# died or stayed unseen. Returns 1 (after reporting) if one fails to come up.
sa_wait_nodes() {  # ARM NODE...
  local arm="$1"; shift
  local node topics i rc=0 all=() pids=() up=()
  for node in "$@"; do
    topics="$(sa_node_topics "$node" "$arm")"
    [ -z "$topics" ] && continue
    i="$(sa_index "$node")" || sa_die "unknown process $node"
    # shellcheck disable=SC2206
    all+=($topics); pids+=(--pid "${SA_PIDS[$i]}"); up+=("$node is up ($topics)")
  done
  [ ${#all[@]} -eq 0 ] && return 0
  softarm wait-topics "${all[@]}" --timeout "$SA_TIMEOUT" "${pids[@]}" --quiet \
    2>>"$SA_RUN_DIR/wait-topics.log" || rc=$?
  [ -n "$SA_INTERRUPTED" ] && return 130
  if [ "$rc" = 0 ]; then
    for i in "${up[@]}"; do sa_say "$i"; done
    return 0
  fi
  [ "$rc" = 1 ] && sa_say "not every node seen publishing within $SA_TIMEOUT s ($(tail -n 1 \
    "$SA_RUN_DIR/wait-topics.log" | sed 's/^wait-topics: //')); asking node by node"
  for node in "$@"; do
    SA_WAIT_TRIES=1 sa_wait_node "$node" "$arm" || return 1
  done
}

# Start NODES of ARM (all at once: they find each other through DDS), then wait for their
# topics. Returns 1 (after reporting) if one fails to come up.
sa_start_graph() {  # ARM NODE...
  local arm="$1"; shift
  local node
  for node in "$@"; do
    sa_start_node "$node" "$arm"
  done
  sa_wait_nodes "$arm" "$@"
}

# --view: start the `viewer` node (Foxglove WebSocket on 127.0.0.1:SA_VIEW_PORT) and wait
# until it listens; reports and returns 1 if it dies or does not come up in time.
sa_start_view() {  # ARM [KEY=VALUE...]
  [ "$SA_VIEW" = 1 ] || return 0
  command -v viewer >/dev/null 2>&1 || sa_die "--view: the viewer node is not installed (run scripts/setup.sh)"
  sa_start_node viewer "$@" "port=$SA_VIEW_PORT"
  local i deadline=$(( SECONDS + SA_TIMEOUT ))
  i="$(sa_index viewer)"
  until grep -q 'Foxglove view on' "$SA_RUN_DIR/viewer.log" 2>/dev/null; do
    [ -n "$SA_INTERRUPTED" ] && return 130
    if sa_reap "$i"; then
      sa_report_failure viewer "exited (code ${SA_RC[$i]}) before serving the view"; return 1
    fi
    [ $SECONDS -lt $deadline ] || { sa_report_failure viewer "not serving after $SA_TIMEOUT s"; return 1; }
    sleep 0.2
  done
  python -c 'import sys
from softarm_control.params.sofm_controller import load_controller_config
from softarm_control.view.layout import write_layout
write_layout(load_controller_config(sys.argv[1]).cameras, sys.argv[2])' \
    "$1" "$SA_RUN_DIR/foxglove_layout.json" || sa_die "--view: cannot write the Foxglove layout"
  sa_say "live view: ws://127.0.0.1:$SA_VIEW_PORT (in Foxglove: Open connection -> Foxglove" \
         "WebSocket -> that URL; Layouts -> Import from file: $SA_RUN_DIR/foxglove_layout.json)"
}

# sa_select_nodes: set `nodes` to the script's GRAPH, or to the --only subset in `only`,
# each name checked against GRAPH.
sa_select_nodes() {
  nodes=("${GRAPH[@]}")
  if [ ${#only[@]} -gt 0 ]; then
    for n in "${only[@]}"; do
      case " ${GRAPH[*]} " in *" $n "*) ;; *) sa_die "--only: unknown node '$n' (nodes: ${GRAPH[*]})" ;; esac
    done
    nodes=("${only[@]}")
  fi
}

# --- the hardware side of the graph (hardware.sh, demo.sh --hardware) ------------------------

# Start the arm's hardware nodes of NODE... (servo_bridge, camera, target_detector; `camera`
# = one process per `camera_<name>:` section of config/hardware.yaml) on wall-clock time,
# with config/hardware.yaml, and wait for them. EMULATE=1: first `softarm emulate-drive` on
# PORT (default <run dir>/drive) sharing its scene in <run dir>/scene (SA_SCENE) for the
# emulated cameras of config/hardware_emulated.yaml. servo_bridge gets PORT and the
# KEY=VALUEs of the array SA_BRIDGE_ARGS. Returns 1 (after reporting) if one fails.
sa_start_hardware() {  # EMULATE PORT NODE...
  local emulate="$1" port="$2" n i cams procs=()
  shift 2
  SA_SIM_TIME=0          # real arm: every node on wall-clock time
  SA_SCENE=''
  if [ "$emulate" = 1 ]; then
    [ -n "$port" ] || port="$SA_RUN_DIR/drive"
    SA_SCENE="$SA_RUN_DIR/scene"
    # No physical target marker in the emulated scene (--hide-target): unattended runs use
    # virtual targets; a detector seeing the ring would hand the controllers a target.
    sa_start emulate-drive softarm emulate-drive --link "$port" --stats "$SA_RUN_DIR/drive_stats.json" \
      --scene "$SA_SCENE" --hide-target
    # The emulator creates the link once its pseudo-terminal is open.
    for _ in $(seq 1 $(( SA_TIMEOUT * 10 ))); do
      [ -e "$port" ] && break
      i="$(sa_index emulate-drive)"
      sa_reap "$i" && { sa_report_failure emulate-drive "exited (code ${SA_RC[$i]}) before opening $port"; return 1; }
      sleep 0.1
    done
    [ -e "$port" ] || { sa_report_failure emulate-drive "did not create $port within $SA_TIMEOUT s"; return 1; }
    sa_say "emulated drive on $port"
    # Before any --params file: the user's files still override the emulated cameras' settings.
    SA_EXTRA_PARAMS=(--params-file "$SA_ROOT/config/hardware_emulated.yaml"
                     ${SA_EXTRA_PARAMS[@]+"${SA_EXTRA_PARAMS[@]}"})
  elif [ -n "$port" ] && [ ! -e "$port" ]; then
    sa_die "--port $port: no such device (is the drive connected? or use --emulate)"
  fi
  for n in "$@"; do
    if [ "$n" = camera ]; then
      mapfile -t cams < <(grep -oE '^camera_[A-Za-z0-9_]+:' "$SA_ROOT/config/hardware.yaml" | tr -d :)
      [ ${#cams[@]} -gt 0 ] || sa_die "no camera_<name>: section in config/hardware.yaml for the camera node (add one per camera, or use --no-camera)"
      procs+=("${cams[@]}")
    else
      procs+=("$n")
    fi
  done
  sa_say "hardware: ${procs[*]}"
  for n in "${procs[@]}"; do
    case "$n" in
      servo_bridge) sa_start_node servo_bridge hardware "port='$port'" \
                      ${SA_BRIDGE_ARGS[@]+"${SA_BRIDGE_ARGS[@]}"} ;;
      camera_*) if [ -n "$SA_SCENE" ]; then
                  sa_start_named "$n" camera hardware "scene_file='$SA_SCENE'"
                else
                  sa_start_named "$n" camera hardware
                fi ;;
      *) sa_start_node "$n" hardware ;;
    esac
  done
  sa_wait_nodes hardware "${procs[@]}"
}
