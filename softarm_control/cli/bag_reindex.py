"""`softarm bag-reindex DIR`: make an interrupted recording a complete bag (like `ros2 bag
reindex`): `storage.reindex` moves the file a killed `bag_record` left into the folder
(mcap: rewritten with its summary) and writes metadata.yaml from the storage files."""

from __future__ import annotations

import argparse
import sys

from softarm_control.bags.storage import BagError, BagReader, interrupted, reindex


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', metavar='DIR', help='rosbag2 folder')


def run(args: argparse.Namespace) -> int:
    try:
        was = interrupted(args.bag)
        count = reindex(args.bag)
        with BagReader(args.bag) as reader:   # what a reader now finds
            topics = ', '.join(f'{t} ({i.count})' for t, i in sorted(reader.topics.items()))
    except BagError as exc:
        print(f'softarm bag-reindex: error: {exc}', file=sys.stderr)
        return 1
    state = 'interrupted recording recovered' if was else 'metadata rewritten'
    print(f'softarm bag-reindex: {args.bag}: {state}, {count} messages: {topics}')
    return 0
