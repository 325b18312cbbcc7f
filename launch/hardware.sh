#!/usr/bin/env bash
# The node graph on the real arm: servo_bridge on the drive's serial line and a camera source
# instead of the simulator, each node its own process over real DDS, wall-clock time.
#
#   launch/hardware.sh --port /dev/ttyX [--emulate] [--dry-run] [--no-camera] [--only NODE...]
#                      [--network] [--view] [--run-dir DIR] [--params FILE] [--timeout S] [--grace S]
#
# Starts servo_bridge (port from --port), a `camera` process per `camera_<name>:` section of
# config/hardware.yaml, target_detector, sofm_controller and cerebellar_corrector with
# config/hardware.yaml; logs under runs/<timestamp>/; a fresh
# ROS_DOMAIN_ID unless one is set; DDS discovery on this host unless --network (anyone who
# can reach the graph can command the arm's pressures). Runs until Ctrl-C or a node dying,
# then stops every process it started and says which one failed and where its log is.
#   --emulate      no hardware: `softarm emulate-drive --link PATH` (the MuJoCo SoftArm behind
#                  the documented drive protocol on a pseudo-terminal) and the bridge on PATH;
#                  PATH is --port if given, else <run dir>/drive; the cameras are emulated
#                  too (source emulated: MuJoCo renderings of the emulator's arm, shared
#                  through <run dir>/scene) with the settings of config/hardware_emulated.yaml
#   --dry-run      servo_bridge logs the pressures it would send and never sends them (VENT,
#                  heartbeats and encoders go on): try a graph on the real arm without moving it
#   Safety on the real arm (config/hardware.yaml, servo_bridge): pressure limits, watchdog,
#   slow first movement after every vent; `ros2 topic pub --once /emergency_stop
#   std_msgs/msg/Empty` (or the servo_bridge/emergency_stop service) vents at once; Ctrl-C
#   vents before the bridge exits.
#   --no-camera    do not start the `camera` node (images come from elsewhere)
#   --only NODE... start a subset (for a graph spread over several hosts)
#   --view         the live Foxglove view on ws://127.0.0.1:8765 (--view-port P), as sim.sh's;
#                  the reach error from the triangulated visual/hand and visual/target
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

GRAPH=(servo_bridge camera target_detector sofm_controller cerebellar_corrector)

usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//' >&2; exit 2; }

sa_parse_common "$@"
port=''
emulate=0
bridge_args=()
camera=1
only=()
set -- ${SA_REST[@]+"${SA_REST[@]}"}
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage ;;
    --port) [ $# -ge 2 ] || sa_die "--port needs a device path"; port="$2"; shift ;;
    --emulate) emulate=1 ;;
    --dry-run) bridge_args+=("dry_run=true") ;;
    --no-camera) camera=0 ;;
    --only) shift
            while [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; do only+=("$1"); shift; done
            [ ${#only[@]} -gt 0 ] || sa_die "--only needs at least one of: ${GRAPH[*]}"
            continue ;;
    *) sa_die "unknown argument '$1' (see --help)" ;;
  esac
  shift
done
sa_select_nodes
if [ "$camera" = 0 ]; then
  kept=(); for n in "${nodes[@]}"; do [ "$n" = camera ] || kept+=("$n"); done; nodes=("${kept[@]}")
fi
if [ "$emulate" = 0 ] && [ -z "$port" ]; then
  case " ${nodes[*]} " in *" servo_bridge "*) sa_die "--port /dev/ttyX is required (or --emulate)" ;; esac
fi

sa_setup
sa_begin hardware.sh
hw=() ctl=()
for n in "${nodes[@]}"; do
  case "$n" in servo_bridge|camera|target_detector) hw+=("$n") ;; *) ctl+=("$n") ;; esac
done
SA_BRIDGE_ARGS=(${bridge_args[@]+"${bridge_args[@]}"})
sa_start_hardware "$emulate" "$port" ${hw[@]+"${hw[@]}"} || exit 1
# The controllers take the arm's own sections (config/softarm.yaml: cameras, map, corrector).
for n in ${ctl[@]+"${ctl[@]}"}; do sa_start_node "$n" softarm; done
[ ${#ctl[@]} -eq 0 ] || sa_wait_nodes softarm "${ctl[@]}" || exit 1
sa_start_view hardware || exit 1      # no ground truth here: reach error from visual/*
sa_say "graph up; Ctrl-C to stop"
sa_supervise
