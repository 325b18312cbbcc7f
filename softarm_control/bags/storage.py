"""Reading and writing rosbag2 bags with `rosbags` (pure: no rclpy).

Three jobs, one module, because they share the typestore, the error type and the layout:

- `BagReader`: opens a bag (directory, or a bare .db3/.mcap file), and turns every way a bag
  can be bad (missing, truncated, corrupt, unknown message type, missing topic) into a
  `BagError` that names the bag and the topic.
- `BagWriter`: writes a derived bag (fixture, detections) into a hidden temporary folder
  next to the target and renames it into place on success, so a failure leaves nothing
  half-written. The target must not exist.
- `RecordingWriter`: live recording (`bag_record`), laid out as `ros2 bag record` does: one
  storage file `<name>_0.<ext>` per recording, split into `<name>_1`, ... only when a
  maximum duration or size is asked for. `rosbags` commits only on close (sqlite3: one
  transaction; mcap: a 1 MB chunk in memory, the summary at the end), so every `flush_s`
  (1 s) the open file is made durable (sqlite3: commit; mcap: the chunk is closed and
  flushed): a SIGKILL loses at most about a second. `reindex` (`softarm bag-reindex`) then
  turns such an interrupted recording into a complete bag (mcap: the file rewritten with
  its summary; metadata.yaml from the files).

Topic names: written fully qualified, as rosbag2 does (`/joint_states`), so every reader
that asks for `/joint_states` finds it. `BagReader` gives topics by their contract name
(`joint_states`, `softarm_msgs.names`) whichever way a bag spells them, so bags with
unqualified names (older recordings) read the same.

Messages stay CDR bytes end to end: the recorder writes what rclpy received with
`raw=True`, the player publishes the bytes as they are.
"""

from __future__ import annotations

import array
import functools
import heapq
import importlib
import os
import shutil
import sqlite3
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from io import StringIO
from pathlib import Path
from struct import error as struct_error
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapFileWriter
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.rosbag2.writer import dump_qos_v9
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore
from ruamel.yaml import YAML

from softarm_core.process import alive
from softarm_msgs.qos import QosSpec

STORAGES: dict[str, StoragePlugin] = {'sqlite3': StoragePlugin.SQLITE3, 'mcap': StoragePlugin.MCAP}
BAG_VERSION = 9
METADATA = 'metadata.yaml'
REPLAY_MIN_DEPTH = 100
_OPEN_DIR = '.open'  # where the file being recorded lives, inside the bag folder
_EXTENSIONS = {'.db3': 'sqlite3', '.mcap': 'mcap'}
_PID_FILE = 'recorder.pid'


def qualified(topic: str) -> str:
    """The fully qualified name rosbag2 stores: 'joint_states' -> '/joint_states'."""
    return '/' + topic.lstrip('/')


def contract_name(topic: str) -> str:
    """The name of `softarm_msgs.names`: '/joint_states' -> 'joint_states'."""
    return topic.lstrip('/')


class BagError(Exception):
    """A bag cannot be read or written; the text names the bag (and the topic if one)."""


@functools.lru_cache(maxsize=1)
def typestore() -> Typestore:
    """The message types of ROS 2 Kilted (the wire types of the contract are all in it)."""
    return get_typestore(Stores.ROS2_KILTED)


def type_hash(msgtype: str) -> str:
    """RIHS01 hash of `msgtype` ('pkg/msg/Name'), as rclpy reports it; unknown raises BagError."""
    store = typestore()
    if msgtype not in store.fielddefs:
        raise BagError(f'message type {msgtype!r} is not in the ROS 2 Kilted typestore')
    return store.hash_rihs01(msgtype)


def message_class(msgtype: str) -> Any:
    """'pkg/msg/Name' -> the generated Python message class (for rclpy publishers and
    subscriptions); BagError if its interface package is not installed."""
    pkg, sep, name = msgtype.partition('/msg/')
    try:
        if not sep:
            raise ValueError(msgtype)
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError, ValueError):
        raise BagError(f'message type {msgtype!r}: no Python message package provides it') from None


# --- QoS, kept as plain values so this module needs no rclpy ----------------------------------

_INFINITE = QosTime(sec=0x7FFFFFFF, nsec=0xFFFFFFFF)


def offered_qos(depth: int, reliable: bool, latched: bool) -> Qos:
    """The QoS a publisher offered, as stored in the bag's metadata."""
    return Qos(history=QosHistory.KEEP_LAST, depth=int(depth),
               reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
               deadline=_INFINITE, lifespan=_INFINITE, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=_INFINITE, avoid_ros_namespace_conventions=False)


def replay_qos(offered: Sequence[Qos], default: QosSpec = QosSpec(depth=10)) -> QosSpec:
    """QoS to republish a topic with: reliable / latched only if every recorded publisher was.

    Same rule as `ros2 bag play`: a latched topic (camera poses) stays latched so that late
    joiners get it; a best-effort one (images) stays best effort.
    """
    if not offered:
        return default
    reliable = all(q.reliability == QosReliability.RELIABLE for q in offered)
    latched = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offered)
    depth = max([q.depth for q in offered if q.depth > 0] or [default.depth])
    if reliable and not latched:
        # A player publishes in bursts (rate 0, or after being preempted): a deeper history
        # lets a momentarily slow reliable subscriber catch up instead of losing samples.
        # (A latched topic keeps its depth: that is how many late joiners get.)
        depth = max(depth, REPLAY_MIN_DEPTH)
    return QosSpec(depth=depth, reliable=reliable, latched=latched)


# --- reading ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str
    count: int
    qos: tuple[Qos, ...]


@dataclass(frozen=True)
class BagMessage:
    topic: str
    msgtype: str
    timestamp_ns: int  # receive time at recording (the node's clock: sim time if it used it)
    data: bytes        # CDR


# A damaged storage file can fail anywhere in the storage plugins (sqlite3 errors, struct
# unpacking, overflowing lengths, bad enum values...): all of it means "corrupt bag".
_READ_ERRORS = (Exception,)


class BagReader:
    """A bag opened for reading. Use as a context manager.

    path: a rosbag2 folder (with metadata.yaml) or a bare .db3 / .mcap file.
    recover: an interrupted recording (`bag_record` killed) is first made complete with
    `reindex` (then `recovered` is True); without it, such a bag is a BagError saying so.
    Topics (`topics`, `messages`, `require`) go by contract name (see the module docstring).
    """

    def __init__(self, path: str | Path, recover: bool = False) -> None:
        self.path = Path(path)
        self.recovered = False
        if not self.path.exists():
            raise BagError(f'{self.path}: no such bag')
        if interrupted(self.path):
            if not recover:
                raise BagError(f'{self.path}: an interrupted recording (its recorder was '
                               f'killed); make it a complete bag with `softarm bag-reindex '
                               f'{self.path}`')
            reindex(self.path)
            self.recovered = True
        if self.path.is_dir() and not (self.path / METADATA).is_file():
            raise BagError(f'{self.path}: not a rosbag2 folder, no {METADATA}')
        self._reader = Reader(self.path)
        try:
            self._reader.open()
        except _READ_ERRORS as exc:
            raise BagError(f'{self.path}: cannot open bag: {_why(exc)}') from None
        self._open = True
        conns = self._reader.connections
        self._by_topic: dict[str, list[Any]] = {}
        for conn in conns:
            self._by_topic.setdefault(contract_name(conn.topic), []).append(conn)
        self.topics: dict[str, TopicInfo] = {
            topic: TopicInfo(topic, cs[0].msgtype, sum(c.msgcount for c in cs),
                             tuple(q for c in cs for q in c.ext.offered_qos_profiles))
            for topic, cs in self._by_topic.items()}

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._open:
            self._open = False
            try:
                self._reader.close()
            except Exception:  # noqa: BLE001 - closing a broken bag must not mask the real error
                pass

    @property
    def start_ns(self) -> int:
        return int(self._reader.start_time)

    @property
    def end_ns(self) -> int:
        """One past the last message (rosbags convention)."""
        return int(self._reader.end_time)

    @property
    def message_count(self) -> int:
        return int(self._reader.message_count)

    def require(self, topics: Iterable[str], msgtype: str | None = None) -> None:
        """BagError naming the bag and each topic that is absent (or of another type)."""
        topics = [contract_name(t) for t in topics]
        missing = [t for t in topics if t not in self.topics]
        if missing:
            raise BagError(f'{self.path}: missing topic(s) {missing}; the bag has '
                           f'{sorted(self.topics)}')
        if msgtype is not None:
            for t in topics:
                if self.topics[t].msgtype != msgtype:
                    raise BagError(f'{self.path}: topic {t!r} has type '
                                   f'{self.topics[t].msgtype}, expected {msgtype}')

    def check_types(self, topics: Iterable[str] | None = None) -> None:
        """BagError for a topic whose type the typestore does not know (cannot be decoded)."""
        store = typestore()
        for t in self.topics if topics is None else topics:
            if self.topics[t].msgtype not in store.fielddefs:
                raise BagError(f'{self.path}: topic {t!r} has unknown message type '
                               f'{self.topics[t].msgtype!r}')

    def messages(self, topics: Iterable[str] | None = None,
                 start_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages in timestamp order (across split files too), optionally filtered."""
        wanted = None if topics is None else {contract_name(t) for t in topics}
        if wanted is not None:
            self.require(sorted(wanted))
        files = self._split_files()
        last = [None]
        try:
            source = self._merged(files, wanted, start_ns) if len(files) > 1 else \
                _file_messages(self._reader, wanted, start_ns)
            for msg in source:
                last[0] = msg.topic
                yield msg
        except _READ_ERRORS as exc:
            raise BagError(f'{self.path}: corrupt or truncated data (after a message on '
                           f'{last[0] or "?"!r}): {_why(exc)}') from None

    def _split_files(self) -> list[tuple[int, Path]]:
        """(start ns, path) of each storage file of a split bag, from metadata.yaml."""
        if not self.path.is_dir():
            return []
        info = _load_yaml(self.path / METADATA)['rosbag2_bagfile_information']
        files = info.get('files') or []
        if len(files) != len(info.get('relative_file_paths', [])):
            return []  # no per-file times: read the files one after the other
        return sorted((int(f['starting_time']['nanoseconds_since_epoch']),
                       self.path / Path(f['path']).name) for f in files)

    @staticmethod
    def _merged(files: list[tuple[int, Path]], wanted: set[str] | None,
                start_ns: int | None) -> Iterator[BagMessage]:
        """k-way merge by timestamp of the split files (a busy recorder's segments overlap in
        time: it writes in the order it takes messages, the stamps are receive times). Files
        are opened only once the merge reaches their start time, and closed when done."""
        heap: list[tuple[int, int, int, BagMessage, Iterator[BagMessage]]] = []
        readers: list[Reader] = []
        seq = 0
        following = 0
        try:
            while True:
                while following < len(files) and (not heap or files[following][0] <= heap[0][0]):
                    reader = Reader(files[following][1])
                    reader.open()
                    readers.append(reader)
                    it = _file_messages(reader, wanted, start_ns)
                    first = next(it, None)
                    if first is not None:
                        heapq.heappush(heap, (first.timestamp_ns, following, seq, first, it))
                        seq += 1
                    following += 1
                if not heap:
                    return
                _, index, _, msg, it = heapq.heappop(heap)
                yield msg
                following_msg = next(it, None)
                if following_msg is not None:
                    heapq.heappush(heap, (following_msg.timestamp_ns, index, seq, following_msg, it))
                    seq += 1
        finally:
            for reader in readers:
                try:
                    reader.close()
                except Exception:  # noqa: BLE001 - already failing or done
                    pass

    def decode(self, msg: BagMessage) -> Any:
        """CDR -> rosbags message object (attributes as in rclpy; arrays are numpy)."""
        store = typestore()
        if msg.msgtype not in store.fielddefs:
            raise BagError(f'{self.path}: topic {msg.topic!r} has unknown message type '
                           f'{msg.msgtype!r}')
        try:
            return store.deserialize_cdr(msg.data, msg.msgtype)
        except Exception as exc:  # noqa: BLE001 - any decoder failure is a corrupt message
            raise BagError(f'{self.path}: corrupt {msg.msgtype} message on {msg.topic!r} '
                           f'at t={msg.timestamp_ns} ns: {_why(exc)}') from None


def _file_messages(reader: Reader, wanted: set[str] | None,
                   start_ns: int | None) -> Iterator[BagMessage]:
    conns = [c for c in reader.connections if wanted is None or contract_name(c.topic) in wanted]
    if not conns:
        return
    for conn, stamp, data in reader.messages(connections=conns, start=start_ns):
        yield BagMessage(contract_name(conn.topic), conn.msgtype, int(stamp), bytes(data))


def _why(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text if len(text) < 300 else text[:300] + '...'


# --- writing a whole bag atomically -------------------------------------------------------------

def _check_new(path: Path) -> None:
    if path.exists():
        raise BagError(f'{path}: exists already, not overwriting (choose a new folder)')
    if not path.parent.is_dir():
        raise BagError(f'{path}: parent folder {path.parent} does not exist')


def _storage(storage: str) -> StoragePlugin:
    if storage not in STORAGES:
        raise BagError(f'storage {storage!r} is not one of {sorted(STORAGES)}')
    return STORAGES[storage]


class _Topics:
    """The topics of a writer: name -> (type, offered QoS), registered on every segment."""

    def __init__(self) -> None:
        self.items: dict[str, tuple[str, tuple[Qos, ...]]] = {}

    def add(self, topic: str, msgtype: str, qos: Sequence[Qos]) -> bool:
        topic = qualified(topic)
        if topic in self.items:
            if self.items[topic][0] != msgtype:
                raise BagError(f'topic {topic!r}: type {msgtype} conflicts with '
                               f'{self.items[topic][0]} already in the bag')
            return False
        type_hash(msgtype)  # unknown type: BagError now, not a broken bag later
        self.items[topic] = (msgtype, tuple(qos))
        return True

    def connect(self, writer: Writer) -> dict[str, Any]:
        return {t: writer.add_connection(t, mt, typestore=typestore(), offered_qos_profiles=list(q))
                for t, (mt, q) in self.items.items()}


class BagWriter:
    """A derived bag, written in a temporary sibling folder and renamed into place on close.

    Use as a context manager: an exception inside the block removes the temporary folder.
    """

    def __init__(self, path: str | Path, storage: str = 'sqlite3') -> None:
        self.path = Path(path)
        _check_new(self.path)
        self._tmp = self.path.parent / f'.{self.path.name}.tmp{time.monotonic_ns()}'
        self._tmp.mkdir()
        # rosbags names the storage file after the folder: keep the final name inside.
        self._writer = Writer(self._tmp / self.path.name, version=BAG_VERSION,
                              storage_plugin=_storage(storage))
        self._writer.open()
        self._topics = _Topics()
        self._conns: dict[str, Any] = {}

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """topic: stored fully qualified (`qualified`), whichever way it is given."""
        if self._topics.add(topic, msgtype, qos):
            self._conns[qualified(topic)] = self._writer.add_connection(
                qualified(topic), msgtype, typestore=typestore(), offered_qos_profiles=list(qos))

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        if qualified(topic) not in self._conns:
            raise BagError(f'{self.path}: topic {topic!r} was not added before writing')
        self._writer.write(self._conns[qualified(topic)], int(timestamp_ns), data)

    def close(self) -> None:
        self._writer.close()
        _check_new(self.path)
        (self._tmp / self.path.name).rename(self.path)
        self._tmp.rmdir()

    def abort(self) -> None:
        try:
            self._writer.abort()
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: object, *rest: object) -> None:
        if exc_type is None:
            try:
                self.close()
            except BaseException:
                self.abort()
                raise
        else:
            self.abort()


def serialize(msg: Any, msgtype: str) -> bytes:
    """rosbags message object -> CDR."""
    return bytes(typestore().serialize_cdr(msg, msgtype))


def msgtype_of(msg: Any) -> str:
    """'pkg/msg/Name' of a generated (rosidl) Python message object."""
    pkg = type(msg).__module__.split('.')[0]
    return f'{pkg}/msg/{type(msg).__name__}'


def to_cdr(msg: Any) -> bytes:
    """A generated (rosidl) message, as `softarm_msgs.convert` builds them, -> CDR bytes.

    Without rclpy: the message is copied field by field into the typestore's class of the
    same type and serialized by rosbags. The bytes decode to an equal message with
    rclpy (tested); they are not byte-identical, as Fast CDR leaves padding bytes unset.
    """
    return serialize(_to_rosbags(msg), msgtype_of(msg))


def _to_rosbags(value: Any) -> Any:
    if hasattr(value, 'get_fields_and_field_types'):
        cls = typestore().types[msgtype_of(value)]
        return cls(**{name: _to_rosbags(getattr(value, name))
                      for name in value.get_fields_and_field_types()})
    if isinstance(value, (list, tuple)):
        if value and hasattr(value[0], 'get_fields_and_field_types'):
            return [_to_rosbags(v) for v in value]
        if not value or isinstance(value[0], str):
            return list(value)
        return np.asarray(value)
    if isinstance(value, (array.array, bytes, bytearray, memoryview)):
        return np.frombuffer(value, dtype=np.uint8).copy() if not isinstance(value, array.array) \
            else np.array(value)
    return value


def _load_yaml(path: Path) -> dict[str, Any]:
    return YAML(typ='safe').load(path.read_text())


def _dump_yaml_atomic(path: Path, data: dict[str, Any]) -> None:
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    text = StringIO()
    yaml.dump(data, text)
    tmp = path.with_suffix(path.suffix + '.tmp')
    tmp.write_text(text.getvalue())
    tmp.replace(path)


# --- live recording ---------------------------------------------------------------------------

class RecordingWriter:
    """A live recording that a crash cannot take more than about `flush_s` from (see the
    module docstring).

    max_duration_s / max_size_bytes: start the next file once the open one is this old (wall
    s) or big (0 = never: one file, as `ros2 bag record` without --max-bag-duration /
    --max-bag-size). Call `write` for each message and `tick()` regularly (the recorder does it
    from a timer): both flush the open file every `flush_s` and split when a limit is reached.
    The file being written lives in `<bag>/.open/` until closed; `close` leaves a complete bag.
    """

    def __init__(self, path: str | Path, storage: str = 'sqlite3', *, max_duration_s: float = 0.0,
                 max_size_bytes: int = 0, flush_s: float = 1.0) -> None:
        self.path = Path(path)
        _check_new(self.path)
        if not flush_s > 0:
            raise BagError(f'flush period {flush_s} s must be positive')
        if max_duration_s < 0 or max_size_bytes < 0:
            raise BagError(f'--max-bag-duration {max_duration_s}, --max-bag-size '
                           f'{max_size_bytes}: must be >= 0 (0 = no split)')
        self._plugin = _storage(storage)
        self.max_duration_s = float(max_duration_s)
        self.max_size_bytes = int(max_size_bytes)
        self.flush_s = float(flush_s)
        self.path.mkdir()
        (self.path / _OPEN_DIR).mkdir()
        # Who records: a reader must not "recover" a recording that is still going on.
        (self.path / _OPEN_DIR / _PID_FILE).write_text(str(os.getpid()))
        self._topics = _Topics()
        self._closed: list[dict[str, Any]] = []  # metadata of each closed file
        self._writer: Writer | None = None
        self._conns: dict[str, Any] = {}
        self._count = 0
        self._opened_at = 0.0
        self._flushed_at = 0.0
        self._dirty = False
        self.message_count = 0

    @property
    def files(self) -> int:
        """Storage files closed so far."""
        return len(self._closed)

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """topic: stored fully qualified (`qualified`), whichever way it is given."""
        if self._topics.add(topic, msgtype, qos) and self._writer is not None:
            self._conns[qualified(topic)] = self._writer.add_connection(
                qualified(topic), msgtype, typestore=typestore(), offered_qos_profiles=list(qos))

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        if qualified(topic) not in self._topics.items:
            raise BagError(f'{self.path}: topic {topic!r} was not added before writing')
        if self._writer is None:
            self._open_file()
        assert self._writer is not None
        self._writer.write(self._conns[qualified(topic)], int(timestamp_ns), data)
        self._count += 1
        self._dirty = True
        self.message_count += 1
        self.tick()

    def tick(self, now: float | None = None) -> None:
        """Flush every `flush_s`; close the file (the next message opens another) at a limit."""
        if self._writer is None:
            return
        now = time.monotonic() if now is None else now
        if self._dirty and now - self._flushed_at >= self.flush_s:
            _flush(self._writer)
            self._flushed_at, self._dirty = now, False
            if self.max_size_bytes and self._file_size() >= self.max_size_bytes:
                self._close_file()
                return
        if self._count and self.max_duration_s and now - self._opened_at >= self.max_duration_s:
            self._close_file()

    def close(self) -> None:
        """Close the open file and remove the scratch folder; no message: an empty bag."""
        if self._writer is not None and not self._count and self._closed:
            self._writer.abort()  # nothing since the last file: no empty file
            self._writer = None
        if self._writer is None and not self._closed:
            self._open_file()
        if self._writer is not None:
            self._close_file()
        shutil.rmtree(self.path / _OPEN_DIR, ignore_errors=True)

    def _file_size(self) -> int:
        assert self._writer is not None
        return sum(f.stat().st_size for f in self._writer.path.iterdir())

    def _open_file(self) -> None:
        name = f'{self.path.name}_{len(self._closed)}'
        folder = self.path / _OPEN_DIR / name
        shutil.rmtree(folder, ignore_errors=True)
        self._writer = Writer(folder, version=BAG_VERSION, storage_plugin=self._plugin)
        self._writer.open()
        self._conns = self._topics.connect(self._writer)
        self._count = 0
        self._opened_at = self._flushed_at = time.monotonic()
        self._dirty = False

    def _close_file(self) -> None:
        assert self._writer is not None
        writer, self._writer = self._writer, None
        writer.close()
        folder = writer.path
        meta = _load_yaml(folder / METADATA)['rosbag2_bagfile_information']
        (name,) = meta['relative_file_paths']
        (folder / name).rename(self.path / name)  # same file system: atomic
        shutil.rmtree(folder, ignore_errors=True)
        self._closed.append(meta)
        _dump_yaml_atomic(self.path / METADATA,
                          {'rosbag2_bagfile_information': merge_segment_metadata(self._closed)})


def _flush(writer: Writer) -> None:
    """Make what `writer` took so far survive a crash. rosbags has no public flush: its
    sqlite3 storage holds one transaction until close, its mcap storage the current chunk in
    memory; so commit the transaction, or close the chunk and flush the file."""
    storage = writer.storage
    if isinstance(getattr(storage, 'conn', None), sqlite3.Connection):
        storage.conn.commit()
    elif hasattr(storage, 'close_chunk'):
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
    else:  # a rosbags version whose storages look otherwise: refuse rather than lose data
        raise BagError(f'cannot flush a {type(storage).__name__}: unsupported rosbags version')


# --- recovery of an interrupted recording ---------------------------------------------------

def interrupted(path: str | Path) -> bool:
    """True for a recording whose recorder died before closing it (`RecordingWriter`);
    BagError for one whose recorder is still running."""
    open_dir = Path(path) / _OPEN_DIR
    if not open_dir.is_dir():
        return False
    try:
        pid = int((open_dir / _PID_FILE).read_text())
    except (OSError, ValueError):
        return True
    if pid != os.getpid() and alive(pid):
        raise BagError(f'{path}: still being recorded (bag_record, pid {pid}); stop it first')
    return True


def reindex(path: str | Path) -> int:
    """Make the bag folder `path` complete again, as `ros2 bag reindex` does; returns the
    number of messages it holds.

    The file of an interrupted recording is moved into the folder (sqlite3: its transaction
    journal rolled back first, keeping what was committed; mcap: the readable records up to
    the last complete chunk rewritten into a file with its summary), and metadata.yaml is
    written from the storage files themselves. A complete bag is only re-described.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f'{path}: not a bag folder')
    open_dir = path / _OPEN_DIR
    if interrupted(path):  # (BagError if its recorder still runs)
        for folder in sorted(open_dir.iterdir()):
            for f in sorted(folder.iterdir()) if folder.is_dir() else ():
                if f.suffix == '.db3':
                    _recover_sqlite(f)
                    f.rename(path / f.name)
                elif f.suffix == '.mcap':
                    _recover_mcap(f, path / f.name)
        shutil.rmtree(open_dir)
    files = sorted((f for f in path.iterdir() if f.suffix in _EXTENSIONS), key=_file_index)
    if not files:
        raise BagError(f'{path}: no .db3 or .mcap storage file to index')
    metas = [m for m in (_file_metadata(f) for f in files) if m is not None]
    if not metas:
        metas = [_file_metadata(files[0], keep_empty=True)]
    merged = merge_segment_metadata(metas)
    _dump_yaml_atomic(path / METADATA, {'rosbag2_bagfile_information': merged})
    return int(merged['message_count'])


def _file_index(f: Path) -> tuple[int, str]:
    stem, _, index = f.stem.rpartition('_')
    return (int(index), f.name) if stem and index.isdigit() else (-1, f.name)


def _recover_sqlite(f: Path) -> None:
    """Open read-write once: sqlite rolls back the hot journal a killed writer left."""
    try:
        conn = sqlite3.connect(f)
        try:
            conn.execute('SELECT count(*) FROM messages').fetchone()
        finally:
            conn.close()
    except sqlite3.Error as exc:
        raise BagError(f'{f}: cannot recover the sqlite3 file: {exc}') from None


def _recover_mcap(src: Path, dst: Path) -> None:
    """The records of `src` up to where it breaks off, rewritten as a complete MCAP `dst`."""
    tmp = dst.with_suffix('.mcap.tmp')
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    with src.open('rb') as fin, tmp.open('wb') as fout:
        out = McapFileWriter(fout, compression=CompressionType.NONE)
        out.start(profile='ros2', library='softarm_control reindex')
        try:
            for rec in StreamReader(fin, emit_chunks=False).records:
                if isinstance(rec, Schema) and rec.id not in schemas:
                    schemas[rec.id] = out.register_schema(rec.name, rec.encoding, rec.data)
                elif isinstance(rec, Channel) and rec.id not in channels:
                    channels[rec.id] = out.register_channel(
                        rec.topic, rec.message_encoding, schemas.get(rec.schema_id, 0),
                        dict(rec.metadata))
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    out.add_message(channels[rec.channel_id], rec.log_time, rec.data,
                                    rec.publish_time, rec.sequence)
        except (McapError, EOFError, ValueError, struct_error):
            pass  # the file breaks off where the recorder was killed: keep what came before
        out.finish()
    tmp.replace(dst)
    src.unlink()


def _file_metadata(f: Path, keep_empty: bool = False) -> dict[str, Any] | None:
    """The `rosbag2_bagfile_information` of one storage file, read from the file itself
    (None for a file without messages, unless keep_empty)."""
    reader = Reader(f)
    try:
        reader.open()
    except _READ_ERRORS as exc:
        raise BagError(f'{f}: cannot read the storage file: {_why(exc)}') from None
    try:
        count = int(reader.message_count)
        if count == 0 and not keep_empty:
            return None
        start = int(reader.start_time) if count else 0
        duration = max(0, int(reader.end_time) - 1 - start) if count else 0
        return {
            'version': BAG_VERSION,
            'storage_identifier': _EXTENSIONS[f.suffix],
            'relative_file_paths': [f.name],
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [{
                'topic_metadata': {
                    'name': c.topic, 'type': c.msgtype,
                    'serialization_format': c.ext.serialization_format,
                    'offered_qos_profiles': dump_qos_v9(c.ext.offered_qos_profiles),
                    'type_description_hash': c.digest},
                'message_count': int(c.msgcount)} for c in reader.connections],
            'compression_format': '', 'compression_mode': '',
            'files': [{'path': f.name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': None,
            'ros_distro': 'rosbags',
        }
    finally:
        reader.close()


def merge_segment_metadata(segments: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One `rosbag2_bagfile_information` for consecutive segments (each a complete file)."""
    first = segments[0]
    starts = [s['starting_time']['nanoseconds_since_epoch'] for s in segments]
    ends = [s['starting_time']['nanoseconds_since_epoch'] + s['duration']['nanoseconds']
            for s in segments]
    topics: dict[tuple[str, str], dict[str, Any]] = {}
    for seg in segments:
        for item in seg['topics_with_message_count']:
            key = (item['topic_metadata']['name'], item['topic_metadata']['type'])
            if key in topics:
                topics[key]['message_count'] += item['message_count']
            else:
                topics[key] = {'topic_metadata': dict(item['topic_metadata']),
                               'message_count': item['message_count']}
    return {
        **first,
        'relative_file_paths': [p for s in segments for p in s['relative_file_paths']],
        'files': [f for s in segments for f in s['files']],
        'starting_time': {'nanoseconds_since_epoch': min(starts)},
        'duration': {'nanoseconds': max(ends) - min(starts)},
        'message_count': sum(s['message_count'] for s in segments),
        'topics_with_message_count': list(topics.values()),
    }
