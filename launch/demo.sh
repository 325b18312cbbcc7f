#!/usr/bin/env bash
# The paper's experiment over the node graph: babble, reach, practice; then the table.
#
#   launch/demo.sh [--arm planar|limb3d|softarm] [--steps N] [--targets N] [--seed S]
#                  [--speed F] [--autosave-every N] [--network] [--view] [--run-dir DIR]
#                  [--params FILE] [--timeout S]
#   launch/demo.sh --hardware (--port DEV | --emulate) [--dry-run] [--steps N] [--targets N] ...
#   launch/demo.sh --resume RUN_DIR [--network] [--view] [--params FILE] [--timeout S]
#
# Starts the graph of launch/sim.sh (simulator with cameras, target_detector,
# sofm_controller, cerebellar_corrector: separate processes over DDS) and the `experiment`
# node, which reaches the test targets with the untrained map (baseline), lets the map babble
# N steps (default 3000), reaches the targets with the trained map (basic), then with local
# linear maps and up to K visually guided corrections from the camera pixels (corrected;
# sofm_controller's `corrections`), then with the cerebellar stage practising each target from
# V_s (cerebellar), every reach scored against the simulator's ground truth. Prints progress, then the table: reach error in % of the workspace per target and
# stage, practice iterations. Writes under runs/<timestamp>/: results.json, results.md,
# map.npz, lattice.png, errors.png, learning_curve.png and every node's log.
#   --steps N    babbling steps (default 3000)
#   --targets N  test targets (default 10: each practised target costs up to the corrector's
#                max_iterations movements, about half a second of wall time each here)
#   --seed S     seed of the test targets (default 1)
#   --speed F    simulated seconds per wall second (default 0: as fast as the compute allows;
#                everything follows the simulator's /clock: the physics waits for every
#                camera frame's render and publish, babbling uses the camera trigger, so no
#                frame is ever behind the state it shows). F > 0 paces it like hardware.
#   --autosave-every N  sofm_controller saves the map with its babbling state to map.npz
#                every N steps (default 100; 0 = only at the end of babbling)
#   --resume RUN_DIR  continue an interrupted demo (crash, Ctrl-C, power loss) in RUN_DIR with
#                its own settings: babbling from the last autosave (at most N steps are done
#                again, with the same commands), the untrained baseline and the workspace
#                measured so far kept; a run whose map stage had finished goes on to practice.
#   --hardware   the real arm: servo_bridge on --port DEV and the camera nodes of
#                config/hardware.yaml instead of the simulator (launch/hardware.sh's graph),
#                wall-clock time; virtual targets (the observed hands of held-out random
#                commands, shown to the controllers as target_px), scored by the stereo
#                cameras (results.json: scored_by cameras). --emulate: the emulated drive and
#                cameras (calibrated by `softarm calibrate --emulate`), and the emulator's
#                ground truth beside the camera scores (results.json: ground_truth)
#   --view       watch it live: a Foxglove WebSocket on ws://127.0.0.1:8765 (--view-port P):
#                camera images with the detections, the map's lattice unfolding over them,
#                the arm from its URDF, the reach error per target (the `viewer` node)
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//' >&2; exit 2; }
is_int() { [[ "$1" =~ ^[0-9]+$ ]] || sa_die "$2 needs a non-negative integer, got '$1'"; }

sa_parse_common "$@"
arm=planar steps=3000 targets=10 seed=1 speed=0 autosave=100 resume=''
hardware=0 emulate=0 port='' SA_BRIDGE_ARGS=()
set -- ${SA_REST[@]+"${SA_REST[@]}"}
own=()
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage ;;
    --resume) [ $# -ge 2 ] || sa_die "--resume needs the run directory of the demo to continue"
              resume="$2"; shift ;;
    --autosave-every) [ $# -ge 2 ] || sa_die "--autosave-every needs N"
                      is_int "$2" --autosave-every; autosave="$2"; own+=("$1"); shift ;;
    --hardware) hardware=1 ;;
    --emulate) emulate=1 ;;
    --port) [ $# -ge 2 ] || sa_die "--port needs a device path"; port="$2"; shift ;;
    --dry-run) SA_BRIDGE_ARGS+=("dry_run=true") ;;
    --arm) [ $# -ge 2 ] || sa_die "--arm needs a name"; arm="$2"; shift ;;
    --steps) [ $# -ge 2 ] || sa_die "--steps needs N"; is_int "$2" --steps; steps="$2"; shift ;;
    --targets) [ $# -ge 2 ] || sa_die "--targets needs N"; is_int "$2" --targets; targets="$2"; shift ;;
    --seed) [ $# -ge 2 ] || sa_die "--seed needs S"; is_int "$2" --seed; seed="$2"; shift ;;
    --speed) [ $# -ge 2 ] || sa_die "--speed needs F"
             [[ "$2" =~ ^[0-9]+(\.[0-9]+)?$ ]] || sa_die "--speed needs a number >= 0, got '$2'"
             speed="$2"; shift ;;
    *) sa_die "unknown argument '$1' (see --help)" ;;
  esac
  case "$1" in --arm|--steps|--targets|--seed|--speed) own+=("$1") ;; esac
  shift
done
if [ -n "$resume" ]; then
  # The run's own settings (demo.conf, written when it started), checked like the options.
  [ ${#own[@]} -eq 0 ] || sa_die "--resume takes the run's own settings; drop ${own[*]}"
  [ -d "$resume" ] || sa_die "--resume: no such run directory: $resume"
  [ -f "$resume/demo.conf" ] || sa_die "--resume: $resume/demo.conf missing (not a demo run directory?)"
  [ -z "$SA_RUN_DIR" ] || sa_die "--resume RUN_DIR is the run directory; drop --run-dir"
  while IFS='=' read -r key value; do
    case "$key" in
      arm) arm="$value" ;;
      steps|targets|seed|autosave) is_int "$value" "demo.conf $key"; printf -v "$key" '%s' "$value" ;;
      speed) [[ "$value" =~ ^[0-9]+(\.[0-9]+)?$ ]] || sa_die "demo.conf speed: '$value'"; speed="$value" ;;
      '') ;;
      *) sa_die "$resume/demo.conf: unknown key '$key'" ;;
    esac
  done < "$resume/demo.conf"
  SA_RUN_DIR="$resume"
fi
if [ "$hardware" = 1 ]; then
  [ -z "$resume" ] || sa_die "--resume is not supported with --hardware yet"
  [ "$emulate" = 1 ] || [ -n "$port" ] || sa_die "--hardware needs --port /dev/ttyX (or --emulate)"
  arm=softarm
elif [ "$emulate" = 1 ] || [ -n "$port" ]; then
  sa_die "--emulate and --port go with --hardware"
fi
case "$arm" in planar|limb3d|softarm) ;; *) sa_die "--arm: '$arm' is not one of planar limb3d softarm" ;; esac
[ "$steps" -ge 1 ] && [ "$targets" -ge 1 ] || sa_die "--steps and --targets must be >= 1"

sa_setup
sa_begin demo.sh
start_s=$SECONDS
if [ -z "$resume" ]; then
  printf 'arm=%s\nsteps=%s\ntargets=%s\nseed=%s\nspeed=%s\nautosave=%s\n' \
    "$arm" "$steps" "$targets" "$seed" "$speed" "$autosave" > "$SA_RUN_DIR/demo.conf"
fi
exp_mode=()
if [ "$hardware" = 1 ]; then
  GRAPH=(sofm_controller cerebellar_corrector)
  sa_say "hardware arm ($([ "$emulate" = 1 ] && echo emulated || echo "$port")), $steps babbling steps, $targets virtual targets, seed $seed, wall-clock time"
  sa_start_hardware "$emulate" "$port" servo_bridge camera target_detector || exit 1
  exp_mode=("scoring=cameras")
  [ -n "$SA_SCENE" ] && exp_mode+=("truth_scene_file='$SA_SCENE'")
else
  GRAPH=(softarm_sim target_detector sofm_controller cerebellar_corrector)
  sa_say "arm $arm, $steps babbling steps, $targets targets, seed $seed, sim speed ${speed}x (0 = max)"
  sa_start_node softarm_sim "$arm" "speed_factor=$speed"
  sa_start_node target_detector "$arm"
fi
# An existing map.npz (--resume) is loaded: the controller babbles on from its autosave.
sa_start_node sofm_controller "$arm" "map_file='$SA_RUN_DIR/map.npz'" \
  "autosave_every=$autosave"
# The corrector runs from start to end: the workspace extent it needs (delta-hat's
# reference) is measured while babbling, and the experiment hands it over as the parameter
# workspace_extent_px before practice (no restart); its task memory goes into the map file.
sa_start_node cerebellar_corrector "$arm" "memory_file='$SA_RUN_DIR/map.npz'"
sa_wait_nodes "$arm" "${GRAPH[@]}" || exit 1
sa_start_view "$arm" || exit 1
exp=("run_dir='$SA_RUN_DIR'" "map_file='$SA_RUN_DIR/map.npz'" "steps=$steps"
     "targets=$targets" "seed=$seed" ${exp_mode[@]+"${exp_mode[@]}"})
# Stage map: untrained baseline, babbling, basic and corrected reaches. The corrector passes the map's commands through
# meanwhile (the stage is off, and it has no workspace extent yet).
if [ -n "$resume" ] && python -c 'import json, sys
r = json.load(open(sys.argv[1]))
t = r.get("targets") or []
# the map stage ended (complete results), or practice had begun: the map stage is done
done = t and all(x.get("basic_m") is not None for x in t) and (
    r.get("complete") or any(x.get("cerebellar_m") is not None for x in t))
sys.exit(0 if done else 1)' \
    "$SA_RUN_DIR/results.json" 2>/dev/null; then
  sa_say "resume: the map stage of $SA_RUN_DIR had finished; going on to practice"
else
  [ -n "$resume" ] && sa_say "resume: continuing the map stage of $SA_RUN_DIR"
  SA_TEE=1 sa_start_node experiment "$arm" "${exp[@]}" "stage=map" \
    "resume=$([ -n "$resume" ] && echo true || echo false)"
  rc=0; sa_supervise experiment || rc=$?
  [ "$rc" = 0 ] || exit "$rc"
  sa_stop_one experiment
fi
# Stage practice: the cerebellar stage on the same targets, merged into results.json (the
# experiment first sets the corrector's workspace_extent_px to the one babbling measured).
SA_TEE=1 sa_start_node experiment "$arm" "${exp[@]}" "stage=practice"
rc=0; sa_supervise experiment || rc=$?
[ "$rc" = 0 ] || exit "$rc"
echo
cat "$SA_RUN_DIR/results.md"
sa_say "wall time $(( SECONDS - start_s )) s; results in $SA_RUN_DIR"
