"""launch/lib.sh's `sa_reap`: whether a node has exited, judged without a child process.

A child of the script shares its process group, so the Ctrl-C sent to the script kills it
too. When `sa_reap` read the node's state with awk, a Ctrl-C that landed during that read
made the failed read look like an exited node; `wait` then blocked on a live node that had
never been sent SIGINT, and the script hung until killed (seen under load). With nothing to
run on PATH, any child would fail the same way: `sa_reap` must still tell alive from gone.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]

SCRIPT = """
set -uo pipefail
source "$LIB"
sleep 30 & SA_PIDS=($!); SA_NAMES=(node); SA_RC=('')
PATH=/nonexistent              # from here on, no external command can run
sa_reap 0 && echo "reaped while alive" || echo "alive"
kill -KILL "${SA_PIDS[0]}"
for _ in 1 2 3 4 5 6 7 8 9 10; do sa_reap 0 && break; read -r -t 0.1 < /dev/zero || true; done
echo "rc ${SA_RC[0]}"
"""


def test_sa_reap_tells_a_live_node_from_an_exited_one_with_builtins_only(tmp_path):
    script = tmp_path / 'reap.sh'
    script.write_text(SCRIPT)
    out = subprocess.run(['bash', str(script)], env={'LIB': str(ROOT / 'launch' / 'lib.sh'),
                                                      'PATH': '/usr/bin:/bin'},
                         capture_output=True, text=True, timeout=20)
    assert out.stdout.split('\n')[:2] == ['alive', 'rc 137'], (out.stdout, out.stderr)
