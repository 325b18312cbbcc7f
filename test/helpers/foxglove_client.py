"""A small Foxglove WebSocket client for the tests (the `websockets` package, protobuf decoding).

Speaks the protocol as a Foxglove app does: subprotocol `foxglove.sdk.v1` (or the older
`foxglove.websocket.v1`), reads `serverInfo` and `advertise`, sends `subscribe`, and decodes
binary `messageData` frames (opcode 1: subscription id u32, log time u64, payload) with the
schema the server advertised: protobuf (a FileDescriptorSet, base64) or JSON.

The reader thread only stores the raw payloads; they are decoded in the thread that asks for
them (`wait_for`), so protobuf (upb) objects are only ever made and read in one thread. Decoding
in the reader thread while the test thread worked on earlier results segfaulted the test process
once (a fresh-clone run, `MessageToDict` in the reader thread). The descriptor pools are kept
for the client's life, since the message classes come from them.
"""

from __future__ import annotations

import base64
import json
import struct
import threading
import time
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.json_format import MessageToDict
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
MESSAGE_DATA = 1


class FoxgloveClient:
    def __init__(self, url: str, timeout: float = 10.0) -> None:
        self.channels: dict[str, dict] = {}       # topic -> advertised channel
        self._raw: dict[str, list[bytes]] = {}     # topic -> payloads, in arrival order
        self._decoded: dict[str, list[Any]] = {}   # topic -> decoded payloads (a prefix of _raw)
        self._subscriptions: dict[int, str] = {}
        self._decoders: dict[str, Any] = {}
        self._pools: list[Any] = []                # alive as long as the classes made from them
        self._lock = threading.Lock()
        self._ws = None
        self._connected = threading.Event()
        self._error: BaseException | None = None
        self._reader = threading.Thread(target=self._read, args=(url, timeout), daemon=True)
        self._reader.start()
        if not self._connected.wait(timeout + 5):
            raise AssertionError(f'no connection to {url} within {timeout} s')
        if self._error is not None:
            raise AssertionError(f'cannot connect to {url}: {self._error}')

    def _read(self, url: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while True:     # the server may still be starting
            try:
                ws_cm = connect(url, subprotocols=SUBPROTOCOLS, open_timeout=timeout, max_size=None)
                break
            except OSError as exc:
                if time.monotonic() > deadline:
                    self._error = exc
                    self._connected.set()
                    return
                time.sleep(0.2)
        with ws_cm as ws:
            self._ws = ws
            self._connected.set()
            try:
                for frame in ws:
                    if isinstance(frame, str):
                        self._on_text(json.loads(frame))
                    elif frame and frame[0] == MESSAGE_DATA:
                        self._on_data(frame)
            except ConnectionClosed:
                pass

    def _on_data(self, frame: bytes) -> None:
        sub_id, _log_time = struct.unpack_from('<IQ', frame, 1)
        with self._lock:
            topic = self._subscriptions.get(sub_id)
            if topic is not None:
                self._raw.setdefault(topic, []).append(bytes(frame[13:]))

    def _on_text(self, msg: dict) -> None:
        if msg.get('op') == 'advertise':
            with self._lock:
                for ch in msg['channels']:
                    self.channels[ch['topic']] = ch
        elif msg.get('op') == 'unadvertise':
            with self._lock:
                for topic, ch in list(self.channels.items()):
                    if ch['id'] in msg['channelIds']:
                        del self.channels[topic]

    def _decode(self, topic: str, payload: bytes) -> Any:
        with self._lock:
            ch = self.channels[topic]
        if ch['encoding'] == 'json':
            return json.loads(payload)
        if topic not in self._decoders:
            files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(ch['schema']))
            pool = descriptor_pool.DescriptorPool()
            for f in files.file:
                pool.Add(f)
            self._pools.append(pool)
            self._decoders[topic] = message_factory.GetMessageClass(
                pool.FindMessageTypeByName(ch['schemaName']))
        msg = self._decoders[topic].FromString(payload)
        out = MessageToDict(msg, preserving_proto_field_name=True)
        if ch['schemaName'] == 'foxglove.CompressedImage':
            out['data'] = msg.data         # the bytes, not base64
        return out

    def wait_for_channels(self, topics: list[str], timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while not set(topics) <= set(self.channels):
            if time.monotonic() > deadline:
                raise AssertionError(f'channels {sorted(set(topics) - set(self.channels))} '
                                     f'never advertised; have {sorted(self.channels)}')
            time.sleep(0.05)

    def subscribe(self, topics: list[str]) -> None:
        self.wait_for_channels(topics)
        subs = []
        with self._lock:
            for topic in topics:
                sub_id = len(self._subscriptions) + 1
                self._subscriptions[sub_id] = topic
                subs.append({'id': sub_id, 'channelId': self.channels[topic]['id']})
        self._ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def wait_for(self, topic: str, count: int = 1, timeout: float = 30.0,
                 condition=None) -> list[Any]:
        """The first `count` decoded messages on `topic` (satisfying `condition`, if given)."""
        deadline = time.monotonic() + timeout
        while True:
            got = [m for m in self._decode_new(topic) if condition is None or condition(m)]
            if len(got) >= count:
                return got[:count]
            if time.monotonic() > deadline:
                raise AssertionError(f'{len(got)} of {count} messages on {topic} within {timeout} s')
            time.sleep(0.05)

    def _decode_new(self, topic: str) -> list[Any]:
        """Every message on `topic` so far, decoded here (in the caller's thread)."""
        with self._lock:
            raw = list(self._raw.get(topic, []))
        decoded = self._decoded.setdefault(topic, [])
        decoded.extend(self._decode(topic, payload) for payload in raw[len(decoded):])
        return decoded

    def close(self) -> None:
        if self._ws is not None:
            self._ws.close()
        self._reader.join(timeout=5)
