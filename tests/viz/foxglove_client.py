"""Test helpers speaking Foxglove: protobuf decoding from a schema's FileDescriptorSet, and
a minimal WebSocket client of the Foxglove protocol (serverInfo, advertise, subscribe,
binary message data)."""

from __future__ import annotations

import asyncio
import base64
import json
import struct
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

# The SDK 0.30 server answers only its current name of the protocol; older servers (and
# the Foxglove app) speak foxglove.websocket.v1, so offer both.
SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
MESSAGE_DATA = 0x01  # server binary opcode: subscription id u32, log time u64, payload

_classes: dict[str, Any] = {}


def message_class(name: str, descriptor_set: bytes) -> Any:
    """The protobuf class of `name` from a serialized FileDescriptorSet (cached by name)."""
    cls = _classes.get(name)
    if cls is None:
        pool = descriptor_pool.DescriptorPool()
        for f in descriptor_pb2.FileDescriptorSet.FromString(descriptor_set).file:
            pool.Add(f)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
        _classes[name] = cls
    return cls


def decode(message: Any) -> Any:
    """A foxglove.messages object -> its protobuf message (dicts of JSON topics as they are)."""
    if isinstance(message, dict):
        return message
    schema = message.get_schema()
    return message_class(schema.name, schema.data).FromString(message.encode())


def decode_payload(encoding: str, schema_name: str, schema: bytes, payload: bytes) -> Any:
    if encoding == "json":
        return json.loads(payload)
    assert encoding == "protobuf", encoding
    return message_class(schema_name, schema).FromString(payload)


async def collect(url: str, topics: set[str], timeout: float, on_subscribed=None) -> dict:
    """Connect, subscribe to `topics` as they are advertised, and return {topic: decoded
    first message} once each has one (or when `timeout` passes). `on_subscribed` (sync) is
    called after subscribing, e.g. to start publishing."""
    import websockets

    got: dict[str, Any] = {}
    channels: dict[int, dict] = {}
    by_sub: dict[int, dict] = {}
    async with websockets.connect(url, subprotocols=SUBPROTOCOLS, proxy=None, max_size=None) as ws:
        info = json.loads(await asyncio.wait_for(ws.recv(), timeout))
        assert info["op"] == "serverInfo", info
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        subscribed = False
        while set(got) < topics and loop.time() < deadline:
            try:
                frame = await asyncio.wait_for(ws.recv(), max(0.01, deadline - loop.time()))
            except TimeoutError:
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "advertise":
                    subs = []
                    for ch in msg["channels"]:
                        if ch["topic"] in topics and ch["id"] not in channels:
                            channels[ch["id"]] = ch
                            sub_id = len(by_sub) + 1
                            by_sub[sub_id] = ch
                            subs.append({"id": sub_id, "channelId": ch["id"]})
                    if subs:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    if set(c["topic"] for c in channels.values()) >= topics and not subscribed:
                        subscribed = True
                        if on_subscribed is not None:
                            on_subscribed(dict(channels))
                continue
            assert frame[0] == MESSAGE_DATA, frame[:1]
            sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
            ch = by_sub[sub_id]
            if ch["topic"] in got:
                continue
            schema = ch.get("schema", "")
            raw = base64.b64decode(schema) if ch["encoding"] == "protobuf" else schema.encode()
            got[ch["topic"]] = decode_payload(ch["encoding"], ch["schemaName"], raw, frame[13:])
    return {"messages": got, "channels": channels, "server": info}
