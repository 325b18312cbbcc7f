"""Every node's CPU share over 15 s of a demo's babbling (its defaults, 2 targets; planar
unless ARM is given).

    python bench/results/idle-nodes-2026-12-21/demo_cpu.py [ROS_DOMAIN_ID [ARM]]

With scripts/env.sh sourced, from the repository root. The window starts 5 s after the
experiment says `phase babble`; the demo is stopped (SIGINT) after it.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time

import psutil

NODE = re.compile(r'softarm_control/(\w+) --ros-args')


def main(domain: str, arm: str = 'planar') -> int:
    run_dir = tempfile.mkdtemp(prefix='demo-cpu-')
    env = {**os.environ, 'ROS_DOMAIN_ID': domain, 'PYTHONUNBUFFERED': '1'}
    demo = subprocess.Popen(['launch/demo.sh', '--arm', arm, '--targets', '2', '--run-dir',
                             run_dir], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        for line in demo.stdout:
            if 'phase babble' in line:
                break
        time.sleep(5.0)
        nodes = {}
        for proc in psutil.process_iter(['cmdline']):
            cmd = ' '.join(proc.info['cmdline'] or [])
            found = NODE.search(cmd)
            if found and f'ROS_DOMAIN_ID={domain}' in ' '.join(f'{k}={v}' for k, v in
                                                                proc.environ().items()):
                nodes[found.group(1)] = proc
        before = {name: sum(proc.cpu_times()[:2]) for name, proc in nodes.items()}
        start = time.monotonic()
        time.sleep(15.0)
        wall = time.monotonic() - start
        for name, proc in sorted(nodes.items()):
            share = 100 * (sum(proc.cpu_times()[:2]) - before[name]) / wall
            print(f'{name:22s} {share:6.2f} % of a core')
    finally:
        os.killpg(demo.pid, signal.SIGINT)
        demo.wait(timeout=60)
    return 0


if __name__ == '__main__':
    sys.exit(main(*(sys.argv[1:3] or ['86'])))
