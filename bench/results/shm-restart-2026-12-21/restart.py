"""Kill a subscriber and start another at once: does the new one hear the simulator?

    python bench/results/shm-restart-2026-12-21/restart.py ROUNDS [fixed]

With scripts/env.sh sourced. Fast DDS picks each subscriber's participant id, as it does for
any process; `fixed` gives each one of its own (tried in test_faults, then dropped:
see this directory's README).
"""

from __future__ import annotations

import signal
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
sys.path[:0] = [str(ROOT / 'test'), str(ROOT / 'test' / 'integration')]

from test_faults import SMALL, SUBSCRIBER  # noqa: E402

from helpers.ros_graph import RosGraph  # noqa: E402
from softarm_core.paths import arm_config  # noqa: E402
from softarm_msgs import names  # noqa: E402


def _listener_profile(directory: Path, k: int) -> Path:
    """A Fast DDS profile giving subscriber `k` the participant id 20 + k % 90 (below 120,
    so its ports stay in the domain's range)."""
    path = directory / f'listener{k}.xml'
    path.write_text('<profiles xmlns="http://www.eprosima.com">\n'
                    '  <participant profile_name="listener" is_default_profile="true">\n'
                    f'    <rtps><participantID>{20 + k % 90}</participantID></rtps>\n'
                    '  </participant>\n'
                    '</profiles>\n')
    return path


def main(rounds: int, fixed: bool) -> int:
    logs = Path(tempfile.mkdtemp(prefix='shm-restart-'))
    graph = RosGraph(logs)
    try:
        params = logs / 'small.yaml'
        params.write_text(SMALL)
        graph.start('softarm_sim', '--ros-args', '--params-file', str(arm_config('planar')),
                    '--params-file', str(params), name='softarm_sim')
        graph.wait_for_topics([names.JOINT_STATES, names.image_raw('overhead')], timeout=60)
        silent = 0
        for k in range(rounds):
            env = {'FASTDDS_DEFAULT_PROFILES_FILE': str(_listener_profile(logs, k))} \
                if fixed else None
            graph.start(sys.executable, '-c', SUBSCRIBER, name=f'l{k}', env=env)
            t0 = time.monotonic()
            while 'got both' not in graph.log(f'l{k}') and time.monotonic() - t0 < 30:
                time.sleep(0.05)
            heard = 'got both' in graph.log(f'l{k}')
            silent += not heard
            print(k, 'ok' if heard else 'SILENT', f'{time.monotonic() - t0:.1f} s', flush=True)
            graph.stop(f'l{k}', sig=signal.SIGKILL)
        print('silent', silent, 'of', rounds)
        return 0
    finally:
        graph.close()


if __name__ == '__main__':
    sys.exit(main(int(sys.argv[1]), len(sys.argv) > 2 and sys.argv[2] == 'fixed'))
