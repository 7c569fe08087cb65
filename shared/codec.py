"""msgpack codec for `shared.messages`: numpy arrays travel as raw bytes after a msgpack
header that records each one's dtype, shape and place; they decode as read-only views of
the payload (no copy). Every failure
raises `CodecError` whose `kind` says what was wrong."""

from __future__ import annotations

from typing import Any

import msgpack
import numpy as np
from pydantic import ValidationError

from shared.messages import REGISTRY, SCHEMA_VERSION, Message

ARRAY_EXT = 42
MAX_BYTES = 32 * 1024 * 1024  # a 320x240 RGB-D-instance frame is ~0.8 MB
_DTYPES = frozenset(
    ["bool", "uint8", "int8", "uint16", "int16", "uint32", "int32", "int64", "uint64"]
    + ["float16", "float32", "float64"]
)


class CodecError(ValueError):
    """One typed error for every decode/encode failure. `kind` is one of: size, msgpack,
    schema, version, validation, array."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind = kind
        self.detail = detail


class _Encoder:
    """Collects array buffers while msgpack packs the header: arrays become small ext
    records (dtype, shape, offset, nbytes) pointing into the raw buffer section."""

    def __init__(self) -> None:
        self.buffers: list[memoryview] = []
        self.offset = 0

    def default(self, obj: Any) -> Any:
        if isinstance(obj, np.ndarray):
            if obj.dtype.name not in _DTYPES:
                raise CodecError("array", f"dtype {obj.dtype.name} is not supported on the wire")
            a = np.ascontiguousarray(obj)
            ref = msgpack.packb([a.dtype.str, list(a.shape), self.offset, a.nbytes])
            if a.nbytes:
                self.buffers.append(memoryview(a).cast("B"))
                self.offset += a.nbytes
            return msgpack.ExtType(ARRAY_EXT, ref)
        if isinstance(obj, np.generic):
            return obj.item()
        raise TypeError(f"cannot encode {type(obj).__name__}")


def encode(msg: Message, max_bytes: int = MAX_BYTES) -> bytes:
    """Wire layout: u32 little-endian header length | msgpack header | raw array buffers."""
    fields = {name: getattr(msg, name) for name in type(msg).model_fields}
    fields["schema"] = msg.schema_name
    enc = _Encoder()
    try:
        head = msgpack.packb(fields, default=enc.default, use_bin_type=True)
    except CodecError:
        raise
    except (TypeError, ValueError, OverflowError) as e:
        raise CodecError("validation", f"{msg.schema_name}: cannot encode ({e})") from e
    size = 4 + len(head) + enc.offset
    if size > max_bytes:
        raise CodecError("size", f"{msg.schema_name} is {size} bytes, limit {max_bytes}")
    return b"".join([len(head).to_bytes(4, "little"), head, *enc.buffers])


class _ArrayRef:
    __slots__ = ("dtype", "shape", "offset", "nbytes")

    def __init__(self, dtype: np.dtype, shape: list[int], offset: int, nbytes: int) -> None:
        self.dtype, self.shape, self.offset, self.nbytes = dtype, shape, offset, nbytes


def _ext_hook(code: int, data: bytes) -> Any:
    if code != ARRAY_EXT:
        raise CodecError("msgpack", f"unknown ext type {code}")
    try:
        dtype_str, shape, offset, nbytes = msgpack.unpackb(data, raw=False)
        dtype = np.dtype(dtype_str)
    except Exception as e:  # malformed record: any of msgpack's or numpy's errors
        raise CodecError("array", f"bad array header ({e})") from e
    if dtype.name not in _DTYPES or dtype.byteorder not in "=<|":
        raise CodecError("array", f"dtype {dtype_str!r} is not allowed")
    if not isinstance(shape, list) or not all(isinstance(s, int) and 0 <= s < 2**31 for s in shape):
        raise CodecError("array", f"bad shape {shape!r}")
    if not (isinstance(offset, int) and isinstance(nbytes, int) and offset >= 0 and nbytes >= 0):
        raise CodecError("array", f"bad buffer reference offset={offset!r} nbytes={nbytes!r}")
    n = 1
    for s in shape:
        n *= s
    if n * dtype.itemsize != nbytes:
        raise CodecError(
            "array",
            f"shape {tuple(shape)} of {dtype.name} needs "
            f"{n * dtype.itemsize} bytes, header says {nbytes}",
        )
    return _ArrayRef(dtype, shape, offset, nbytes)


def _resolve(value: Any, buf: memoryview) -> Any:
    if isinstance(value, _ArrayRef):
        if value.offset + value.nbytes > len(buf):
            raise CodecError(
                "array",
                f"array of {value.nbytes} bytes at {value.offset} runs past "
                f"the {len(buf)}-byte buffer section",
            )
        count = value.nbytes // value.dtype.itemsize
        return np.frombuffer(buf, value.dtype, count, value.offset).reshape(value.shape)
    if isinstance(value, list):
        return [_resolve(v, buf) for v in value]
    if isinstance(value, dict):
        return {k: _resolve(v, buf) for k, v in value.items()}
    return value


def decode(
    data: bytes | bytearray | memoryview,
    expected: type[Message] | None = None,
    max_bytes: int = MAX_BYTES,
) -> Message:
    """Decode and validate one message; `expected` restricts the schema."""
    if len(data) > max_bytes:
        raise CodecError("size", f"payload is {len(data)} bytes, limit {max_bytes}")
    view = memoryview(data)
    if len(view) < 4:
        raise CodecError("msgpack", f"payload of {len(view)} bytes is shorter than the header")
    head_len = int.from_bytes(view[:4], "little")
    if head_len > len(view) - 4:
        raise CodecError("msgpack", f"header length {head_len} exceeds payload {len(view)}")
    try:
        obj = msgpack.unpackb(
            view[4 : 4 + head_len], raw=False, ext_hook=_ext_hook, strict_map_key=True
        )
    except CodecError:
        raise
    except Exception as e:  # msgpack raises many types (ExtraData, StackError, ValueError...)
        raise CodecError("msgpack", f"not a msgpack message ({type(e).__name__}: {e})") from e
    if not isinstance(obj, dict):
        raise CodecError("msgpack", f"top level is {type(obj).__name__}, expected a map")
    obj = {k: _resolve(v, view[4 + head_len :]) for k, v in obj.items()}
    name = obj.pop("schema", None)
    cls = REGISTRY.get(name) if isinstance(name, str) else None
    if cls is None:
        raise CodecError("schema", f"unknown schema {name!r}")
    if expected is not None and cls is not expected:
        raise CodecError("schema", f"got {name}, expected {expected.schema_name}")
    version = obj.get("schema_version")
    if version != SCHEMA_VERSION:
        raise CodecError(
            "version", f"{name} version {version!r}, this build speaks {SCHEMA_VERSION}"
        )
    try:
        return cls.model_validate(obj)
    except ValidationError as e:
        first = e.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ())) or name
        raise CodecError("validation", f"{name}.{where}: {first.get('msg')}") from e
    except Exception as e:  # a validator tripping on odd input must still be a typed error
        raise CodecError("validation", f"{name}: {type(e).__name__}: {e}") from e
