"""`softarm`: one command for offline work, with subcommands.

Each subcommand lives in its own module that defines `add_arguments(parser)` and
`run(args) -> int`; it is imported only when chosen, so `softarm --help` stays fast and one
broken optional dependency does not take down the others.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    'experiment': ('softarm_control.cli.experiment', "run the paper's experiments in-process"),
    'emulate-drive': ('softarm_control.cli.emulate_drive',
                      'emulated servo drive on a pseudo-terminal, backed by MuJoCo'),
    'train': ('softarm_control.cli.train', 'train the map offline from a babbling bag'),
    'detect': ('softarm_control.cli.detect', 'run the detector over a camera bag'),
    'bag-reindex': ('softarm_control.cli.bag_reindex',
                    'make an interrupted recording (bag_record killed) a complete bag'),
    'bench': ('softarm_control.cli.bench', 'benchmarks and the results report'),
    'render': ('softarm_control.cli.render', 'render every model from every camera to PNG'),
    'calibrate': ('softarm_control.cli.calibrate',
                  "cameras' intrinsics and poses from images of a printed chessboard"),
    'wait-topics': ('softarm_control.cli.wait_topics', 'wait until topics have publishers'),
    'shm-clean': ('softarm_control.cli.shm_clean',
                  'remove Fast DDS shared-memory files left by processes that died'),
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog='softarm', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name, (_module, help_text) in SUBCOMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    if not argv or argv[0] not in SUBCOMMANDS:
        parser.parse_args(argv or ['--help'])
        return 2
    module = importlib.import_module(SUBCOMMANDS[argv[0]][0])
    cmd = argparse.ArgumentParser(prog=f'softarm {argv[0]}', description=SUBCOMMANDS[argv[0]][1])
    module.add_arguments(cmd)
    args = cmd.parse_args(argv[1:])
    try:
        return int(module.run(args) or 0)
    except KeyboardInterrupt:
        print('interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
