#!/usr/bin/env bash
# The node graph on a simulated arm, each node its own process over real DDS.
#
#   launch/sim.sh [planar|limb3d|softarm] [--only NODE...] [--network] [--view] [--run-dir DIR]
#                 [--params FILE] [--timeout S] [--grace S]
#
# Starts softarm_sim, target_detector, sofm_controller and cerebellar_corrector with
# config/<arm>.yaml (the others with use_sim_time), logs under runs/<timestamp>/, a fresh
# ROS_DOMAIN_ID unless one is set, DDS discovery on this host unless --network. Waits until
# each node's topics are up, then runs until Ctrl-C or until a node dies; either way it stops
# every process it started and says which one failed and where its log is.
#   --only NODE...  start a subset (for a graph spread over several hosts)
#   --network       DDS across hosts: discovery on the subnet, UDP on every interface
#                   (config/fastdds_network.xml; shared memory within a host)
#   --view          the live view: a Foxglove WebSocket on ws://127.0.0.1:8765 (--view-port P)
#                   with the camera images and detections, the map's lattice over them, the
#                   arm from its URDF and the reach error (the `viewer` node)
#   --params FILE   an extra parameter file applied after the arm's (e.g. smaller sizes)
#   --timeout S     how long a node may take to bring its topics up (default 60)
#   --grace S       SIGINT-to-SIGKILL grace period when stopping (default 10)
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

GRAPH=(softarm_sim target_detector sofm_controller cerebellar_corrector)

usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//' >&2; exit 2; }

sa_parse_common "$@"
arm=planar
only=()
set -- ${SA_REST[@]+"${SA_REST[@]}"}
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage ;;
    --only) shift
            while [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; do only+=("$1"); shift; done
            [ ${#only[@]} -gt 0 ] || sa_die "--only needs at least one of: ${GRAPH[*]}"
            continue ;;
    planar|limb3d|softarm) arm="$1" ;;
    *) sa_die "unknown argument '$1' (arms: planar limb3d softarm; see --help)" ;;
  esac
  shift
done
sa_select_nodes

sa_setup
sa_begin sim.sh
sa_say "arm $arm: ${nodes[*]}"
sa_start_graph "$arm" "${nodes[@]}" || exit 1
sa_start_view "$arm" || exit 1
sa_say "graph up; Ctrl-C to stop"
sa_supervise
