#!/usr/bin/env python3
"""Make the bag written by another writer: `python scripts/make_standard_bag.py [OUT]`.

The babbling of test/data/babble_planar (camera frames left out), written with rosbags' own
`Writer` directly (not with softarm_control.bags) into an MCAP bag with the names and layout
`ros2 bag record` gives: fully qualified topic names, one storage file `<name>_0.mcap`,
metadata.yaml. The tests replay it and train from it. Default OUT:
test/data/babble_planar_standard (must not exist; delete it to regenerate).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys import Stores, get_typestore

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('out', nargs='?', type=Path, default=ROOT / 'test/data/babble_planar_standard')
    parser.add_argument('--source', type=Path, default=ROOT / 'test/data/babble_planar')
    args = parser.parse_args()
    if args.out.exists():
        print(f'{args.out} exists; delete it to regenerate', file=sys.stderr)
        return 1
    store = get_typestore(Stores.ROS2_KILTED)
    scratch = args.out.parent / f'.{args.out.name}.tmp'
    # rosbags names the storage file after its folder: write <name>_0/, then lay it out.
    folder = scratch / f'{args.out.name}_0'
    scratch.mkdir()
    with Reader(args.source) as reader, Writer(folder, version=9,
                                               storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {}
        for c in reader.connections:
            if c.topic.endswith('image_raw'):
                continue
            conns[c.id] = writer.add_connection('/' + c.topic.lstrip('/'), c.msgtype, typestore=store,
                                                offered_qos_profiles=c.ext.offered_qos_profiles)
        for c, stamp, data in reader.messages():
            if c.id in conns:
                writer.write(conns[c.id], stamp, data)
    args.out.mkdir()
    (folder / f'{folder.name}.mcap').rename(args.out / f'{folder.name}.mcap')
    text = (folder / 'metadata.yaml').read_text()
    (args.out / 'metadata.yaml').write_text(text)
    (folder / 'metadata.yaml').unlink()
    folder.rmdir()
    scratch.rmdir()
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
