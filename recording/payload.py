"""Reading and retargeting wire payloads without decoding their arrays: the recorder only
needs the header (schema, version, seq, send time) and replay only rewrites header fields,
so a 1 MB frame costs a few microseconds, not a full decode and validation."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import msgpack

UNKNOWN = "unknown"  # schema name of a payload whose header does not decode


@dataclass(frozen=True)
class Header:
    schema: str  # message class name, or UNKNOWN
    version: str  # schema version "major.minor", "0.0" when unknown
    seq: int
    sent: float  # the publishing stage's send time (0.0 when unknown)
    stamp: float
    robot_id: str


UNKNOWN_HEADER = Header(UNKNOWN, "0.0", 0, 0.0, 0.0, "")


def _split(payload: bytes) -> tuple[memoryview, memoryview] | None:
    """(msgpack header, raw buffer section) of the codec's layout, or None when it is not."""
    view = memoryview(payload)
    if len(view) < 4:
        return None
    n = int.from_bytes(view[:4], "little")
    if n > len(view) - 4:
        return None
    return view[4 : 4 + n], view[4 + n :]


def _unpack_head(head: memoryview) -> dict[str, Any] | None:
    try:
        # ext records (array references) stay ExtType: they are repacked untouched
        obj = msgpack.unpackb(head, raw=False, strict_map_key=True)
    except Exception:  # any of msgpack's many error types: not our layout
        return None
    return obj if isinstance(obj, dict) else None


def _num(v: Any, kind: type, default: Any) -> Any:
    return v if isinstance(v, kind) and not isinstance(v, bool) else default


def _version(v: Any) -> str:
    """The codec writes [major, minor]; anything else is unknown."""
    if isinstance(v, list) and len(v) == 2 and all(type(x) is int for x in v):
        return f"{v[0]}.{v[1]}"
    return "0.0"


def peek(payload: bytes) -> Header:
    """The header fields of a codec payload; UNKNOWN_HEADER when it is not one."""
    parts = _split(payload)
    obj = _unpack_head(parts[0]) if parts else None
    if obj is None or not isinstance(obj.get("schema"), str):
        return UNKNOWN_HEADER
    return Header(
        schema=obj["schema"],
        version=_version(obj.get("schema_version")),
        seq=_num(obj.get("seq"), int, 0),
        sent=float(_num(obj.get("sent"), (int, float), 0.0)),
        stamp=float(_num(obj.get("stamp"), (int, float), 0.0)),
        robot_id=obj.get("robot_id") if isinstance(obj.get("robot_id"), str) else "",
    )


def rewrite(payload: bytes, **fields: Any) -> bytes:
    """The payload with header `fields` replaced (e.g. robot_id, stamp); the array buffer
    section is copied byte for byte (array references are offsets into it, so they still
    hold). A payload that is not in the codec's layout is returned unchanged."""
    parts = _split(payload)
    obj = _unpack_head(parts[0]) if parts else None
    if obj is None:
        return payload
    obj.update(fields)
    head = msgpack.packb(obj, use_bin_type=True)
    return b"".join([len(head).to_bytes(4, "little"), head, parts[1]])
