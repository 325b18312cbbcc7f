"""Drive-protocol fuzz benchmark: random and mutated frames through the parser and the bridge.

    python -m softarm_control.bench.fuzz_protocol [--frames 1000000] [--seed 1] [--json PATH]

Not a test (it takes minutes); it prints figures and exits 1 if a property is violated.
Each case is one frame's worth of bytes, fed to a fresh `FrameParser` followed by a valid
marker frame, and the same bytes fed to one long-lived `ServoBridge` (ACTIVE, the shipped
calibration and limits), which also gets a random pressure command every case:

- `random`: random bytes (length 0..2 x the longest frame), every 4th led by START.
- `mutated`: a valid frame of a random type (host -> drive and drive -> host), corrupted by one
  of: bit flips (1..8), byte overwrites (1..4), a random payload under the original header,
  insertion, deletion, truncation, a splice of two frames, or a different LEN byte.

Properties (any violation is printed and makes the exit code 1):
- no exception anywhere (parser, decode, bridge receive / command / tick);
- the marker frame after every case comes out of the parser (resynchronisation), unless a
  frame ends inside it (a truncated frame whose last CRC byte was 0xA5 is completed by the
  marker's START, or a corrupt candidate's CRC passes by chance over the marker's bytes):
  counted as `marker lost`;
- every frame the parser accepts from a `mutated` case either is the original, intact, or
  counts as a *corrupt frame accepted*; their number is compared with CRC-16's 2^-16 per
  CRC check of a corrupt candidate (a corrupted frame with more START bytes in it gives the
  parser several candidates; Poisson 99.9 % bound, printed) - corruptions a 16-bit CRC always
  catches (bursts <= 16 bits, LEN intact) must never pass;
- every ENCODERS reading the bridge yields is finite; every SET_PRESSURES the bridge puts on
  the wire decodes to finite pressures inside [min_kpa, max_kpa]; only VENT at the safe
  level otherwise changes pressure.

Accepted corrupt SET_PRESSURES frames (host -> drive corruption that the CRC let through) are
counted with how many carry a pressure outside the bridge limits: the drive's own range check
(NACK_OUT_OF_RANGE, as the emulator does) is what stops those.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from softarm_control.drive.bridge import CommandRejected, ServoBridge
from softarm_control.params.servo_bridge import ServoBridgeConfig
from softarm_core import drive_protocol as dp
from softarm_core.drive_calibration import (
    DriveCalibration,
    load_calibration,
    resolve_calibration_path,
)

MUTATIONS = ('bitflip', 'overwrite', 'payload', 'insert', 'delete', 'truncate', 'splice',
             'length')
#: Corruptions CRC-16/CCITT detects always: a burst of at most 16 bits (one byte overwrite
#: or bit flips within two adjacent bytes) with the frame length unchanged.
_MAX_FRAME = dp.OVERHEAD + dp.MAX_PAYLOAD


@dataclass
class FuzzStats:
    """Counters of one fuzz run (see the module docstring)."""

    cases: int = 0
    random_cases: int = 0
    mutated_cases: int = 0
    mutations: dict[str, int] = field(default_factory=lambda: dict.fromkeys(MUTATIONS, 0))
    bytes_fed: int = 0
    crashes: int = 0
    marker_lost: int = 0
    intact_accepted: int = 0          # the original frame, unchanged (e.g. bytes inserted before)
    corrupted_cases: int = 0       # mutated cases whose corruption touched the frame
    crc_checks: int = 0               # CRC checks of corrupted candidate frames (mutated cases;
                                      # a corrupted frame may hold several STARTs)
    corrupt_accepted: int = 0         # frames out of the parser that were not sent
    corrupt_accepted_by_mutation: dict[str, int] = field(
        default_factory=lambda: dict.fromkeys(MUTATIONS, 0))
    corrupt_unknown_type: int = 0     # CRC passed, TYPE unknown: dropped by the parser
    random_accepted: int = 0          # frames the parser found in random bytes
    random_unknown_type: int = 0
    corrupt_set_pressures: int = 0    # accepted corrupt frames that decode as SET_PRESSURES
    corrupt_set_pressures_out_of_limits: int = 0
    bridge_readings: int = 0
    bridge_commands: int = 0
    bridge_commands_sent: int = 0
    bridge_commands_rejected: int = 0
    wire_set_pressures: int = 0
    wire_violations: int = 0          # a SET_PRESSURES / VENT from the bridge outside limits
    nonfinite_readings: int = 0
    violations: list[str] = field(default_factory=list)
    wall_s: float = 0.0

    def violate(self, text: str) -> None:
        if len(self.violations) < 20:
            self.violations.append(text)

    @property
    def failed(self) -> bool:
        return bool(self.crashes or self.wire_violations
                    or self.nonfinite_readings or self.violations)


def expected_accept_bound(candidates: int, confidence: float = 0.999) -> tuple[float, int]:
    """(expected count, Poisson upper bound at `confidence`) of CRC-16 collisions among
    `candidates` independent random corruptions (each passes with probability 2^-16)."""
    lam = candidates / 65536.0
    k, term = 0, math.exp(-lam)
    total = term
    while total < confidence:
        k += 1
        term *= lam / k
        total += term
    return lam, k


class Fuzzer:
    """Makes the cases and checks the properties; one instance per run."""

    def __init__(self, seed: int, cal: DriveCalibration, cfg: ServoBridgeConfig) -> None:
        self.rng = np.random.default_rng(seed)
        self.cal = cal
        self.cfg = cfg
        self.stats = FuzzStats()
        self.marker = dp.encode(dp.Heartbeat(0x5EA1ED), 0x42)
        self._marker_frame = dp.FrameParser().feed(self.marker)[0]
        self._flush = bytes(_MAX_FRAME)
        self._vent_level = cal.vent_units(cfg.safe_vent_kpa)
        self.now = 0.0
        self.bridge = ServoBridge(cfg, cal)
        self.bridge.connected(self.now)
        self.bridge.receive(dp.encode(dp.Encoders(0, np.zeros(cal.n_joints, np.int64)), 0),
                            self.now)
        self._wire = dp.FrameParser()
        self._time_us = 0

    # --- frames ------------------------------------------------------------------------------

    def valid_message(self) -> dp.Message:
        rng, j = self.rng, self.cal.n_joints
        kind = int(rng.integers(10))
        if kind == 0:
            return dp.SetPressures(rng.integers(0, 65536, (int(rng.integers(1, 17)), 2)))
        if kind == 1:
            return dp.SetPressures(self.cal.kpa_to_units(
                rng.uniform(self.cfg.min_kpa, self.cfg.max_kpa, (j, 2))))
        if kind == 2:
            return dp.Vent(int(rng.integers(0, 65536)))
        if kind == 3:
            return dp.ReadStatus() if rng.random() < 0.5 else dp.ReadEncoders()
        if kind == 4:
            return (dp.Heartbeat if rng.random() < 0.5 else dp.HeartbeatReply)(
                int(rng.integers(0, 2**32)))
        if kind in (5, 6):
            self._time_us = (self._time_us + 10_000) & 0xFFFFFFFF
            n = j if kind == 5 else int(rng.integers(1, 17))
            return dp.Encoders(self._time_us, rng.integers(-2**31, 2**31, n))
        if kind == 7:
            return dp.Status(*(int(x) for x in rng.integers(0, [2**16, 2**32, 2**32])))
        if kind == 8:
            return dp.Ack(int(rng.integers(256)), int(rng.integers(256)))
        return dp.Nack(int(rng.integers(256)), int(rng.integers(256)), int(rng.integers(256)))

    def valid_frame(self) -> bytes:
        return dp.encode(self.valid_message(), int(self.rng.integers(256)))

    def random_bytes(self) -> bytes:
        n = int(self.rng.integers(0, 2 * _MAX_FRAME))
        data = self.rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        if n and self.rng.random() < 0.25:
            data = bytes((dp.START,)) + data[1:]
        return data

    def mutate(self, frame: bytes) -> tuple[bytes, str, bool, list[bytes]]:
        """(corrupted bytes, mutation name, whether a 16-bit CRC always detects it, the valid
        frames that went into it)."""
        rng = self.rng
        b = bytearray(frame)
        n = len(b)
        name = MUTATIONS[int(rng.integers(len(MUTATIONS)))]
        always = False
        sent = [frame]
        if name == 'bitflip':
            k = int(rng.integers(1, 9))
            span = int(rng.integers(1, n))          # flips within a window of `span` bytes
            lo = int(rng.integers(1, n - span + 1))
            for _ in range(k):
                b[lo + int(rng.integers(span))] ^= 1 << int(rng.integers(8))
            always = span <= 2 and lo >= 2          # a burst of <= 16 bits, LEN untouched
        elif name == 'overwrite':
            k = int(rng.integers(1, 5))
            where = [int(rng.integers(1, n)) for _ in range(k)]
            for pos in where:
                b[pos] = int(rng.integers(256))
            always = k == 1 and where[0] >= 2       # one byte, LEN untouched
        elif name == 'payload' and n > dp.OVERHEAD:
            b[dp.HEADER_SIZE:n - dp.CRC_SIZE] = rng.integers(
                0, 256, n - dp.OVERHEAD, dtype=np.uint8).tobytes()
        elif name == 'insert':
            pos = int(rng.integers(0, n + 1))
            b[pos:pos] = rng.integers(0, 256, int(rng.integers(1, 9)), dtype=np.uint8).tobytes()
        elif name == 'delete':
            pos = int(rng.integers(0, n))
            del b[pos:pos + int(rng.integers(1, 9))]
        elif name == 'truncate':
            b = b[:int(rng.integers(0, n))]
        elif name == 'splice':
            other = self.valid_frame()
            sent.append(other)
            b = b[:int(rng.integers(1, n))] + other[int(rng.integers(0, len(other))):]
        else:                                   # 'length' (and 'payload' of an empty frame)
            name = 'length'
            b[1] = int(rng.integers(0, dp.MAX_PAYLOAD + 1))
        return bytes(b), name, always, sent

    # --- one case ----------------------------------------------------------------------------

    def case(self) -> None:
        s = self.stats
        s.cases += 1
        if self.rng.random() < 0.25:
            s.random_cases += 1
            data, name, always, sent = self.random_bytes(), None, False, []
        else:
            s.mutated_cases += 1
            data, name, always, sent = self.mutate(self.valid_frame())
            s.mutations[name] += 1
        s.bytes_fed += len(data)
        try:
            self._parse(data, sent, name, always)
            self._bridge(data)
        except Exception as exc:  # noqa: BLE001 - a crash is what this benchmark counts
            s.crashes += 1
            s.violate(f'case {s.cases}: {type(exc).__name__}: {exc} on {data.hex()}')

    def _parse(self, data: bytes, sent: list[bytes], name: str | None, always: bool) -> None:
        s = self.stats
        parser = dp.FrameParser()
        # The flush releases the marker if a truncated frame's LEN still holds it back (the
        # next bytes on the line would); zeros hold no START.
        frames = parser.feed(data + self.marker) + parser.feed(self._flush)
        checks = parser.stats.crc_errors + parser.stats.frames + parser.stats.unknown_type
        if frames and frames[-1] == self._marker_frame:
            frames = frames[:-1]
            checks -= 1
        else:
            # Only by a frame that ends inside it: a truncated frame whose missing CRC byte
            # was 0xA5 is completed by the marker's START (then the frame is the original).
            s.marker_lost += 1
            if not frames and not parser.stats.unknown_type:
                s.violate(f'case {s.cases}: marker frame lost after {data.hex()}')
        want = [dp.FrameParser().feed(f)[0] for f in sent]
        s.corrupted_cases += bool(sent) and data.find(sent[0]) < 0
        for frame in frames:
            if frame in want:
                s.intact_accepted += 1
                checks -= 1
                continue
            if not sent:
                s.random_accepted += 1
            else:
                s.corrupt_accepted += 1
                s.corrupt_accepted_by_mutation[name] += 1
                if always:
                    s.violate(f'case {s.cases}: a {name} corruption a 16-bit CRC always '
                              f'detects was accepted: {data.hex()}')
            self._check_forged(frame)
        if sent:
            s.crc_checks += checks
            # CRC passes of a corrupt candidate whose TYPE is unknown: dropped by the parser,
            # but a CRC collision all the same.
            s.corrupt_unknown_type += parser.stats.unknown_type
        else:
            s.random_unknown_type += parser.stats.unknown_type

    def _check_forged(self, frame: dp.Frame) -> None:
        """A corrupt frame the CRC let through: what it would do at the drive."""
        try:
            msg = dp.decode(frame)
        except dp.ProtocolError:
            return
        if isinstance(msg, dp.SetPressures):
            s = self.stats
            s.corrupt_set_pressures += 1
            if msg.units.shape[0] == self.cal.n_joints:
                kpa = self.cal.units_to_kpa(msg.units)
                inside = (kpa >= self.cfg.min_kpa) & (kpa <= self.cfg.max_kpa)
                s.corrupt_set_pressures_out_of_limits += not inside.all()
            else:
                s.corrupt_set_pressures_out_of_limits += 1   # wrong J: NACK_BAD_PAYLOAD

    def _bridge(self, data: bytes) -> None:
        s, b = self.stats, self.bridge
        self.now += 0.001
        for reading in b.receive(data, self.now):
            s.bridge_readings += 1
            if not (np.isfinite(reading.position).all() and np.isfinite(reading.velocity).all()):
                s.nonfinite_readings += 1
                s.violate(f'case {s.cases}: non-finite reading {reading}')
        # Keep the link ACTIVE (a good encoder frame now and then), as a live drive would.
        if s.cases % 50 == 0:
            self._time_us = (self._time_us + 10_000) & 0xFFFFFFFF
            b.receive(dp.encode(dp.Encoders(self._time_us, np.zeros(self.cal.n_joints,
                                                                     np.int64)), 0), self.now)
        s.bridge_commands += 1
        try:
            s.bridge_commands_sent += b.command(self.random_command(), self.now)
        except CommandRejected:
            s.bridge_commands_rejected += 1
        b.tick(self.now)
        b.take_events()
        self._check_wire(b.take_output())

    def random_command(self) -> np.ndarray:
        rng, j, hi = self.rng, self.cal.n_joints, self.cfg.max_kpa
        kind = int(rng.integers(6))
        p = rng.uniform(self.cfg.min_kpa, hi, (j, 2))
        if kind == 1:
            p[rng.integers(j), rng.integers(2)] = rng.choice([np.nan, np.inf, -np.inf])
        elif kind == 2:
            p[rng.integers(j), rng.integers(2)] = hi * rng.uniform(1.0, 1e6) + 1e-9
        elif kind == 3:
            p[rng.integers(j), rng.integers(2)] = -rng.uniform(1e-9, 1e6)
        elif kind == 4:
            p = rng.uniform(-hi, 2 * hi, (int(rng.integers(0, 2 * j + 1)), int(rng.integers(1, 4))))
        elif kind == 5:
            p = rng.normal(0.0, 1e300, (j, 2))
        return p

    def _check_wire(self, out: bytes) -> None:
        s = self.stats
        for frame in self._wire.feed(out):
            msg = dp.decode(frame)
            if isinstance(msg, dp.SetPressures):
                s.wire_set_pressures += 1
                kpa = self.cal.units_to_kpa(msg.units)
                if msg.units.shape != (self.cal.n_joints, 2) or not np.isfinite(kpa).all() \
                        or (kpa < self.cfg.min_kpa - 1e-9).any() \
                        or (kpa > self.cfg.max_kpa + 1e-9).any():
                    s.wire_violations += 1
                    s.violate(f'case {s.cases}: the bridge sent {kpa.tolist()} kPa')
            elif isinstance(msg, dp.Vent) and msg.level != self._vent_level:
                s.wire_violations += 1
                s.violate(f'case {s.cases}: the bridge vented to level {msg.level}')


def run(frames: int, seed: int, progress: bool = True) -> FuzzStats:
    cal = load_calibration(resolve_calibration_path('drive_calibration.yaml'))
    cfg = ServoBridgeConfig(max_kpa=min(500.0, cal.max_kpa))   # the shipped hardware.yaml limit
    fuzz = Fuzzer(seed, cal, cfg)
    start = time.perf_counter()
    step = max(frames // 20, 1)
    for i in range(frames):
        fuzz.case()
        if progress and (i + 1) % step == 0:
            print(f'  {i + 1}/{frames} cases, {time.perf_counter() - start:.0f} s, '
                  f'{fuzz.stats.corrupt_accepted} corrupt accepted, '
                  f'{fuzz.stats.crashes} crashes', file=sys.stderr, flush=True)
    fuzz.stats.wall_s = time.perf_counter() - start
    return fuzz.stats


def report(s: FuzzStats) -> str:
    lam, bound = expected_accept_bound(s.crc_checks)
    passes = s.corrupt_accepted + s.corrupt_unknown_type
    rate = passes / max(s.crc_checks, 1)
    lines = [
        f'cases {s.cases} ({s.mutated_cases} mutated frames, {s.random_cases} random byte '
        f'strings), {s.bytes_fed} bytes, {s.wall_s:.0f} s',
        'mutations: ' + ', '.join(f'{k} {v}' for k, v in s.mutations.items()),
        f'crashes {s.crashes}; marker frame lost {s.marker_lost}',
        f'corrupt frames accepted {s.corrupt_accepted} (+ {s.corrupt_unknown_type} CRC passes '
        f'of an unknown TYPE, dropped): {s.corrupted_cases} corrupted frames, {s.crc_checks} '
        f'CRC checks of corrupt candidates, 1 CRC pass in '
        f'{1 / rate if rate else float("inf"):.0f} checks (CRC-16: expected {lam:.1f}, '
        f'99.9 % bound {bound}); accepted by mutation: '
        + ', '.join(f'{k} {v}' for k, v in s.corrupt_accepted_by_mutation.items() if v),
        f'intact originals accepted {s.intact_accepted}; frames found in random bytes '
        f'{s.random_accepted} (+ {s.random_unknown_type} of an unknown TYPE)',
        f'accepted corrupt SET_PRESSURES {s.corrupt_set_pressures}, of which outside the '
        f'limits / wrong J {s.corrupt_set_pressures_out_of_limits} (refused by the drive\'s '
        'range check)',
        f'bridge: {s.bridge_readings} encoder readings ({s.nonfinite_readings} non-finite), '
        f'{s.bridge_commands} random commands: {s.bridge_commands_sent} sent, '
        f'{s.bridge_commands_rejected} rejected; {s.wire_set_pressures} SET_PRESSURES on the '
        f'wire, {s.wire_violations} outside the limits or non-finite',
    ]
    verdict_rate = passes <= bound
    lines.append(f'verdict: {"FAIL" if s.failed or not verdict_rate else "PASS"}')
    lines += [f'  violation: {v}' for v in s.violations]
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--frames', type=int, default=1_000_000, help='cases (default 1e6)')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--json', help='also write the counters here')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')
    args = parser.parse_args(argv)
    if args.frames < 1:
        parser.error('--frames must be >= 1')
    s = run(args.frames, args.seed, progress=not args.quiet)
    text = report(s)
    print(text)
    if args.json:
        from softarm_core import atomic_write
        atomic_write.write_text(args.json, json.dumps(asdict(s), indent=2) + '\n')
    _, bound = expected_accept_bound(s.crc_checks)
    return 1 if s.failed or s.corrupt_accepted + s.corrupt_unknown_type > bound else 0


if __name__ == '__main__':
    sys.exit(main())
