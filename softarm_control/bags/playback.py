"""Playing a bag back in time (pure: publishing is a callback, so no rclpy here).

Timing follows `ros2 bag play`: the message recorded at bag time t is published at
wall time  start + (t - t_first) / rate,  where t_first is the bag's start plus the start
offset; rate 0 plays as fast as possible. With a clock callback, the bag time is published
before every message and at `clock_hz` while waiting, so nodes with `use_sim_time` run on
recorded time. Looping restarts from the start offset right after the last message (the
clock jumps back, as with `ros2 bag play --loop`).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from softarm_control.bags.storage import BagError, BagReader, qualified, replay_qos
from softarm_msgs.qos import QosSpec

_SPIN_S = 0.002  # the last stretch before a due time is busy-waited


def precise_sleep(seconds: float) -> None:
    """time.sleep overshoots by a millisecond or more on a busy machine, and so does
    yielding: sleep until just before the end, then busy-wait the last stretch."""
    until = time.monotonic() + seconds
    if seconds > _SPIN_S:
        time.sleep(seconds - _SPIN_S)
    while time.monotonic() < until:
        pass


@dataclass(frozen=True)
class PlayOptions:
    rate: float = 1.0                       # time factor; 0 = as fast as possible
    loop: bool = False
    start_offset_s: float = 0.0             # skip this much of the bag's beginning
    topics: tuple[str, ...] | None = None   # None = every topic of the bag
    remap: tuple[tuple[str, str], ...] = ()  # (bag topic, published topic)
    clock_hz: float = 100.0                  # clock rate while waiting (with a clock callback)

    def validate(self) -> None:
        if not self.rate >= 0:
            raise BagError(f'--rate {self.rate}: must be >= 0 (0 = as fast as possible)')
        if not self.start_offset_s >= 0:
            raise BagError(f'--start-offset {self.start_offset_s}: must be >= 0')
        if not self.clock_hz > 0:
            raise BagError(f'clock rate {self.clock_hz} Hz: must be > 0')


def parse_remaps(items: Iterable[str]) -> tuple[tuple[str, str], ...]:
    """['from:=to', ...] -> ((from, to), ...), leading slashes dropped (matched by contract name,
    published fully qualified)."""
    out = []
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep or not src.strip('/') or not dst.strip('/'):
            raise BagError(f'--remap {item!r}: expected FROM:=TO')
        out.append((src.strip('/'), dst.strip('/')))
    return tuple(out)


@dataclass(frozen=True)
class Output:
    """Where a bag topic goes: the published name (fully qualified, as `ros2 bag play`), its
    type and QoS."""

    topic: str
    msgtype: str
    qos: QosSpec


@dataclass
class PlayStats:
    messages: int = 0
    passes: int = 0
    wall_s: float = 0.0
    max_late_s: float = 0.0  # worst lateness of a publish against its schedule
    per_topic: dict[str, int] = field(default_factory=dict)

    @property
    def rate_hz(self) -> float:
        return self.messages / self.wall_s if self.wall_s > 0 else float('inf')


def _normalize(topic: str) -> str:
    return topic.lstrip('/')


class Player:
    """Plays `reader`'s messages through callbacks, with the timing of `opts`."""

    def __init__(self, reader: BagReader, opts: PlayOptions) -> None:
        opts.validate()
        self.reader = reader
        self.opts = opts
        by_name = {_normalize(t): t for t in reader.topics}
        if opts.topics is not None:
            missing = [t for t in opts.topics if _normalize(t) not in by_name]
            if missing:
                raise BagError(f'{reader.path}: --topics {missing} not in the bag; it has '
                               f'{sorted(by_name)}')
            chosen = [by_name[_normalize(t)] for t in opts.topics]
        else:
            chosen = list(reader.topics)
        remap = dict(opts.remap)
        unknown = [src for src in remap if src not in by_name]
        if unknown:
            raise BagError(f'{reader.path}: --remap of topic(s) {unknown} not in the bag')
        self.outputs: dict[str, Output] = {}
        for t in chosen:
            info = reader.topics[t]
            out = qualified(remap.get(_normalize(t), _normalize(t)))
            self.outputs[t] = Output(out, info.msgtype, replay_qos(info.qos))
        self.first_ns = reader.start_ns + int(round(opts.start_offset_s * 1e9))
        if reader.message_count and self.first_ns >= reader.end_ns:
            raise BagError(f'{reader.path}: --start-offset {opts.start_offset_s} s is past the '
                           f'end of the bag ({(reader.end_ns - reader.start_ns) / 1e9:.3f} s)')

    def run(self, publish: Callable[[str, bytes], None],
            clock: Callable[[int], None] | None = None, *,
            now: Callable[[], float] = time.monotonic,
            sleep: Callable[[float], None] = precise_sleep,
            stop: Callable[[], bool] = lambda: False,
            progress: bool = False) -> PlayStats:
        """Publish every chosen message as publish(out_topic, cdr_bytes); return stats."""
        stats = PlayStats(per_topic={o.topic: 0 for o in self.outputs.values()})
        rate = self.opts.rate
        period = 1.0 / self.opts.clock_hz
        began = now()
        while not stop():
            stats.passes += 1
            t0 = now()
            next_clock = t0
            last_clock = self.first_ns
            for msg in self.reader.messages(self.outputs, start_ns=self.first_ns):
                if stop():
                    break
                if rate > 0:
                    due = t0 + (msg.timestamp_ns - self.first_ns) / 1e9 / rate
                    while (remaining := due - now()) > 0:
                        if clock is not None and now() >= next_clock:
                            bag_now = self.first_ns + int((now() - t0) * rate * 1e9)
                            # Float rounding must not take the clock back past the last one.
                            last_clock = max(last_clock, min(bag_now, msg.timestamp_ns))
                            clock(last_clock)
                            next_clock += period
                        wait = remaining if clock is None else min(remaining, next_clock - now())
                        sleep(max(0.0, wait))
                        if stop():
                            break
                    stats.max_late_s = max(stats.max_late_s, now() - due)
                if clock is not None:
                    last_clock = max(last_clock, msg.timestamp_ns)
                    clock(last_clock)
                out = self.outputs[msg.topic]
                publish(out.topic, msg.data)
                stats.messages += 1
                stats.per_topic[out.topic] += 1
                if progress and stats.messages % 1000 == 0:
                    print(f'\rreplayed {stats.messages} messages', end='', file=sys.stderr)
            if not self.opts.loop or stats.messages == 0:
                break
        stats.wall_s = now() - began
        if progress and stats.messages >= 1000:
            print(file=sys.stderr)
        return stats
