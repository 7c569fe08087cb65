"""msgpack codec for `shared.messages`: numpy arrays travel as raw bytes after a msgpack
header that records each one's dtype, shape and place; they decode as read-only views of
the payload (no copy). Every failure
raises `CodecError` whose `kind` says what was wrong."""

from __future__ import annotations

from typing import Any

import msgpack
import numpy as np
from pydantic import ValidationError

from shared.messages import REGISTRY, Message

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


# dtype -> wire string for every allowed dtype; `dtype.name` costs ~2 us per call, a dict
# lookup keyed by the dtype object ~0.03 us, and encode/decode do this per array.
_WIRE_STR = {np.dtype(n): np.dtype(n).str for n in _DTYPES}
_FROM_WIRE = {v: k for k, v in _WIRE_STR.items()}

# Array records by content, both ways: a stream's messages repeat the same few records
# (same dtype, shape and place frame after frame), so each is packed, and parsed and checked,
# once. Bounded: cleared when full (garbage headers cannot grow it without limit).
_CACHE_MAX = 4096
_PACKED: dict[tuple, msgpack.ExtType] = {}
_PARSED: dict[bytes, tuple[np.dtype, tuple[int, ...], int, int]] = {}


class _Encoder:
    """Collects array buffers while msgpack packs the header: arrays become small ext
    records (dtype, shape, offset, nbytes) pointing into the raw buffer section."""

    def __init__(self) -> None:
        self.buffers: list[np.ndarray] = []
        self.offset = 0

    def array(self, obj: np.ndarray) -> msgpack.ExtType:
        wire = _WIRE_STR.get(obj.dtype)
        if wire is None:
            raise CodecError("array", f"dtype {obj.dtype.name} is not supported on the wire")
        a = obj if obj.flags.c_contiguous else np.ascontiguousarray(obj)
        key = (wire, a.shape, self.offset, a.nbytes)
        ext = _PACKED.get(key)
        if ext is None:  # ExtType checks its arguments in Python: ~1.8 us a new one
            ext = msgpack.ExtType(ARRAY_EXT, msgpack.packb([wire, list(a.shape), *key[2:]]))
            if len(_PACKED) >= _CACHE_MAX:
                _PACKED.clear()
            _PACKED[key] = ext
        if a.nbytes:
            self.buffers.append(a)  # contiguous: joined as its raw bytes
            self.offset += a.nbytes
        return ext

    def default(self, obj: Any) -> Any:
        if isinstance(obj, np.ndarray):
            return self.array(obj)
        if isinstance(obj, np.generic):
            return obj.item()
        raise TypeError(f"cannot encode {type(obj).__name__}")


class _Meta:
    """Per message class: its field names and wire version, looked up once (pydantic's
    `model_fields` and the version list cost more than the rest of a small header)."""

    __slots__ = ("names", "schema", "version")

    def __init__(self, cls: type[Message]) -> None:
        self.names = tuple(cls.model_fields)
        self.schema = cls.schema_name
        self.version = list(cls.schema_version)


_META: dict[type, _Meta] = {}


def encode(msg: Message, max_bytes: int = MAX_BYTES) -> bytes:
    """Wire layout: u32 little-endian header length | msgpack header | raw array buffers."""
    cls = type(msg)
    meta = _META.get(cls) or _META.setdefault(cls, _Meta(cls))
    enc = _Encoder()
    # Top-level arrays become ext records here: handing msgpack an ndarray sends it through
    # its slow fallback checks before `default` (~5 us per array); nested ones still go there.
    values = msg.__dict__  # pydantic keeps field values here; getattr is ~4x slower
    fields = {}
    for name in meta.names:
        v = values[name]
        fields[name] = enc.array(v) if type(v) is np.ndarray else v
    fields["schema"] = meta.schema
    fields["schema_version"] = meta.version
    try:
        head = msgpack.packb(fields, default=enc.default, use_bin_type=True)
    except CodecError:
        raise
    except (TypeError, ValueError, OverflowError) as e:
        raise CodecError("validation", f"{meta.schema}: cannot encode ({e})") from e
    size = 4 + len(head) + enc.offset
    if size > max_bytes:
        raise CodecError("size", f"{meta.schema} is {size} bytes, limit {max_bytes}")
    return b"".join([len(head).to_bytes(4, "little"), head, *enc.buffers])


def _parse_ref(data: bytes) -> tuple[np.dtype, tuple[int, ...], int, int]:
    """Check one array record (dtype, shape, offset, nbytes) from an untrusted header."""
    try:
        dtype_str, shape, offset, nbytes = msgpack.unpackb(data, raw=False)
        dtype = _FROM_WIRE.get(dtype_str) if type(dtype_str) is str else None
        if dtype is None:  # not a canonical wire string: let numpy parse, then check below
            dtype = np.dtype(dtype_str)
    except Exception as e:  # malformed record: any of msgpack's or numpy's errors
        raise CodecError("array", f"bad array header ({e})") from e
    if dtype not in _WIRE_STR or dtype.byteorder not in "=<|":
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
    return dtype, tuple(shape), offset, nbytes


def _array_hook(buf: memoryview) -> Any:
    """An ext hook that turns array records straight into read-only views of `buf` (the
    buffer section), so no second pass over the decoded header is needed."""

    size = len(buf)

    def hook(code: int, data: bytes) -> Any:
        if code != ARRAY_EXT:
            raise CodecError("msgpack", f"unknown ext type {code}")
        ref = _PARSED.get(data)
        if ref is None:
            ref = _parse_ref(data)
            if len(_PARSED) >= _CACHE_MAX:
                _PARSED.clear()
            _PARSED[data] = ref
        dtype, shape, offset, nbytes = ref
        if offset + nbytes > size:
            raise CodecError(
                "array",
                f"array of {nbytes} bytes at {offset} runs past the {size}-byte buffer section",
            )
        return np.ndarray(shape, dtype, buf, offset)

    return hook


def _check_version(obj: dict, cls: type[Message]) -> None:
    """The compatibility rule (shared.messages): same major, any minor; fields of a newer
    minor that this build does not know are dropped, so an older reader keeps working."""
    version = obj.pop("schema_version", None)
    meta = _META.get(cls) or _META.setdefault(cls, _Meta(cls))
    if version == meta.version and type(version[0]) is int and type(version[1]) is int:
        return  # this build's own version: the common case
    name, (major, minor) = cls.schema_name, cls.schema_version
    if not (
        isinstance(version, list)
        and len(version) == 2
        and all(type(v) is int and v >= 0 for v in version)
    ):
        raise CodecError("version", f"{name}: schema_version {version!r} is not [major, minor]")
    if version[0] != major:
        older = "reader" if version[0] > major else "writer"
        raise CodecError(
            "version",
            f"{name} {version[0]}.{version[1]} cannot be read as this build's {name} "
            f"{major}.{minor}: the major versions differ (a breaking change); upgrade the "
            f"older {older}",
        )
    if version[1] > minor:
        for key in set(obj) - set(cls.model_fields):
            del obj[key]


def decode(
    data: bytes | bytearray | memoryview,
    expected: type[Message] | None = None,
    max_bytes: int = MAX_BYTES,
) -> Message:
    """Decode and validate one message; `expected` restricts the schema."""
    if len(data) > max_bytes:
        raise CodecError("size", f"payload is {len(data)} bytes, limit {max_bytes}")
    n = len(data)
    if n < 4:
        raise CodecError("msgpack", f"payload of {n} bytes is shorter than the header")
    head_len = int.from_bytes(data[:4], "little")
    if head_len > n - 4:
        raise CodecError("msgpack", f"header length {head_len} exceeds payload {n}")
    view = memoryview(data)
    # msgpack reads a small `bytes` header about twice as fast as a memoryview of it
    head = data[4 : 4 + head_len] if type(data) is bytes else view[4 : 4 + head_len]
    try:
        obj = msgpack.unpackb(
            head, raw=False, ext_hook=_array_hook(view[4 + head_len :]), strict_map_key=True
        )
    except CodecError:
        raise
    except Exception as e:  # msgpack raises many types (ExtraData, StackError, ValueError...)
        raise CodecError("msgpack", f"not a msgpack message ({type(e).__name__}: {e})") from e
    if not isinstance(obj, dict):
        raise CodecError("msgpack", f"top level is {type(obj).__name__}, expected a map")
    name = obj.pop("schema", None)
    cls = REGISTRY.get(name) if isinstance(name, str) else None
    if cls is None:
        raise CodecError("schema", f"unknown schema {name!r}")
    if expected is not None and cls is not expected:
        raise CodecError("schema", f"got {name}, expected {expected.schema_name}")
    _check_version(obj, cls)
    try:
        return cls.__pydantic_validator__.validate_python(obj)  # model_validate, one call less
    except ValidationError as e:
        first = e.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ())) or name
        raise CodecError("validation", f"{name}.{where}: {first.get('msg')}") from e
    except Exception as e:  # a validator tripping on odd input must still be a typed error
        raise CodecError("validation", f"{name}: {type(e).__name__}: {e}") from e
