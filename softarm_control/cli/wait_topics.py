"""`softarm wait-topics TOPIC... --timeout S`: block until every topic has a publisher.

Used by the launch scripts to know when a node is up. A TOPIC may be a shell-style pattern
(`camera/*/hand_px`), satisfied by any published topic it matches, because camera names
come from the arm's parameter file. `--pid PID` (repeatable) gives up at once, exit code 3,
when one of those processes has died: there is no point waiting for a dead node's topics.
The ROS domain is the environment's (`ROS_DOMAIN_ID`), as for every node.

Exit codes: 0 all up, 1 timeout (the missing topics are printed), 3 a watched process died.
"""

from __future__ import annotations

import argparse
import fnmatch
import sys
import time

from softarm_core.process import alive

EXIT_TIMEOUT = 1
EXIT_DIED = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('topics', nargs='+', metavar='TOPIC',
                        help='topic name or shell pattern (relative names are taken as absolute)')
    parser.add_argument('--timeout', type=float, default=30.0, metavar='S',
                        help='give up after S seconds (default 30)')
    parser.add_argument('--pid', type=int, action='append', default=[], metavar='PID',
                        help='stop waiting if this process dies (repeatable)')
    parser.add_argument('--quiet', action='store_true', help='print nothing on success')


def _absolute(topic: str) -> str:
    return topic if topic.startswith('/') else '/' + topic


def missing_topics(wanted: list[str], published: set[str]) -> list[str]:
    """The entries of `wanted` (names or patterns) that no published topic satisfies."""
    out = []
    for want in wanted:
        pattern = _absolute(want)
        if any(c in pattern for c in '*?['):
            if not fnmatch.filter(published, pattern):
                out.append(want)
        elif pattern not in published:
            out.append(want)
    return out


def run(args: argparse.Namespace) -> int:
    if args.timeout <= 0:
        print(f'wait-topics: --timeout must be > 0, got {args.timeout}', file=sys.stderr)
        return 2
    from softarm_control.ros.graph_probe import GraphProbe  # rclpy only when used

    start = time.monotonic()
    deadline = start + args.timeout
    with GraphProbe(name='wait_topics') as probe:
        while True:
            missing = missing_topics(args.topics, set(probe.published_topics()))
            if not missing:
                if not args.quiet:
                    print(f'wait-topics: {len(args.topics)} topic(s) up after '
                          f'{time.monotonic() - start:.1f} s', file=sys.stderr)
                return 0
            dead = [p for p in args.pid if not alive(p)]
            if dead:
                print(f'wait-topics: process(es) {dead} died; still missing: {missing}',
                      file=sys.stderr)
                return EXIT_DIED
            if time.monotonic() > deadline:
                # the nodes it does see tell a node that is not there from a topic it lacks
                seen = sorted(probe.node.get_node_names())
                print(f'wait-topics: nodes seen: {seen}', file=sys.stderr)
                print(f'wait-topics: no publisher after {args.timeout:.0f} s for: {missing}',
                      file=sys.stderr)
                return EXIT_TIMEOUT
            time.sleep(0.1)
