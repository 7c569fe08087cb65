"""Every message round-trips bit-exactly; garbage only ever raises CodecError."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shared import codec
from shared import messages as m

H, W = 12, 16


def _rng():
    return np.random.default_rng(0)


def samples() -> list[m.Message]:
    r = _rng()
    inst = r.integers(0, 50, (H, W)).astype(np.int32)
    return [
        m.CameraFrame(
            rgb=r.integers(0, 255, (H, W, 3)).astype(np.uint8),
            depth=r.random((H, W)).astype(np.float32),
            instances=inst,
            intrinsics=(100.0, 100.0, 8.0, 6.0),
            pose=(1.0, -2.0, 0.5),
            seq=7,
        ),
        m.CameraFrame(
            depth=r.random((H, W)).astype(np.float16),
            instances=inst,
            intrinsics=(1.0, 1.0, 0.0, 0.0),
        ),
        m.PerceptionObjects(
            instances=inst,
            instance_ids=[3, 4],
            matched_nodes=[[1, 2], []],
            localized_image=3,
            localized_images=[2, 3, 4],
        ),
        m.Guidance(
            instances=inst,
            instance_ids=[3, 4],
            distances=[1.5, 99.0],
            outlier=99.0,
            intent=(0.0, 1.0),
            intent_valid=True,
            subgoal_from="matched",
            remaining=4.2,
        ),
        m.Intent(source="operator", angle=1.57, frame="world", ttl_s=3.0),
        m.IntentSelect(source="goal"),
        m.Goal(object_id=12, map_path="/tmp/x.map"),
        m.Waypoints(waypoints=r.random((10, 4)).astype(np.float32), intent=(0.6, 0.8)),
        m.VelocityCommand(v=0.2, w=-0.1, bev=r.integers(0, 3, (20, 30)).astype(np.uint8)),
        m.SimTruth(pose=(0.0, 1.0, 2.0), geodesic_to_goal=3.0, success=True),
        m.SimReset(scene_seed=100001, task="opposite"),
        m.ServiceStats(service="planner", received=3, rejected={"stale": 2}, extra={"a": 1.5}),
    ]


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return (
            isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and a.tobytes() == b.tobytes()
        )
    return a == b


@pytest.mark.parametrize("msg", samples(), ids=lambda x: x.schema_name)
def test_roundtrip_bit_exact(msg):
    out = codec.decode(codec.encode(msg))
    assert type(out) is type(msg)
    for name in type(msg).model_fields:
        assert _same(getattr(msg, name), getattr(out, name)), name


@pytest.mark.parametrize("dtype", ["float16", "float32", "uint8", "uint16", "int32"])
def test_array_dtypes_roundtrip(dtype):
    a = (np.arange(H * W) % 250).astype(dtype).reshape(H, W)
    msg = m.ServiceStats(service="x")  # arrays may sit in any field that allows them:
    bev = m.VelocityCommand(v=0.0, w=0.0, bev=a.astype(np.uint8))
    frame = m.CameraFrame(
        depth=a.astype(np.float32), instances=a.astype(np.int32), intrinsics=(1, 1, 1, 1)
    )
    for original in (msg, bev, frame):
        out = codec.decode(codec.encode(original))
        assert codec.encode(out) == codec.encode(original)
    # the raw array section itself, for every dtype
    wp = m.Waypoints(waypoints=np.zeros((2, 4), np.float32))
    object.__setattr__(wp, "waypoints", a)  # bypass validation to reach the codec alone
    head, buf = _split(codec.encode(wp))
    assert buf == a.tobytes()


def _split(payload: bytes) -> tuple[dict, bytes]:
    n = int.from_bytes(payload[:4], "little")
    return msgpack.unpackb(payload[4 : 4 + n], ext_hook=lambda c, d: msgpack.unpackb(d)), payload[
        4 + n :
    ]


def test_decode_is_zero_copy_view():
    msg = samples()[0]
    out = codec.decode(codec.encode(msg))
    assert not out.depth.flags.writeable  # a view of the payload, not a copy


def _kind(payload) -> str:
    with pytest.raises(codec.CodecError) as e:
        codec.decode(payload)
    return e.value.kind


def test_error_kinds_name_the_fault():
    good, _ = _split(codec.encode(m.IntentSelect(source="x")))

    def pack(d: dict) -> bytes:
        b = msgpack.packb(d)
        return len(b).to_bytes(4, "little") + b

    assert _kind(b"\xc1garbage") == "msgpack"
    assert _kind(pack([1, 2])) == "msgpack"
    assert _kind(pack({**good, "schema": "Nope"})) == "schema"
    assert _kind(pack({**good, "schema_version": 99})) == "version"
    assert _kind(pack({**good, "source": 5})) == "validation"
    assert _kind(b"x" * (codec.MAX_BYTES + 1)) == "size"
    wp = codec.encode(samples()[7])
    n = int.from_bytes(wp[:4], "little")
    assert _kind(wp[:-8]) == "array"  # buffer section truncated
    bad_ref = msgpack.ExtType(codec.ARRAY_EXT, msgpack.packb(["<f4", [4, 4], 0, 160]))
    head = msgpack.unpackb(wp[4 : 4 + n], ext_hook=lambda c, d: bad_ref)
    head_b = msgpack.packb(head)
    assert _kind(len(head_b).to_bytes(4, "little") + head_b + wp[4 + n :]) == "array"
    assert _kind((10**6).to_bytes(4, "little") + b"xx") == "msgpack"
    with pytest.raises(codec.CodecError, match="expected IntentSelect"):
        codec.decode(codec.encode(m.Goal(object_id=1)), m.IntentSelect)


def test_shape_validation_names_field():
    with pytest.raises(ValueError, match="instances"):
        m.CameraFrame(
            depth=np.zeros((4, 4), np.float32),
            instances=np.zeros((4, 5), np.int32),
            intrinsics=(1, 1, 1, 1),
        )


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=512))
def test_random_bytes_only_raise_codec_error(data):
    try:
        codec.decode(data)
    except codec.CodecError:
        pass


VALID = [codec.encode(s) for s in samples()]


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(VALID),
    st.lists(st.tuples(st.integers(0, 10**7), st.integers(0, 255)), min_size=1, max_size=8),
    st.integers(0, 10**7),
)
def test_mutated_payloads_only_raise_codec_error(payload, flips, cut):
    b = bytearray(payload)
    for pos, val in flips:
        b[pos % len(b)] = val
    b = bytes(b[: max(1, cut % (len(b) + 1))])
    try:
        codec.decode(b)
    except codec.CodecError:
        pass


def test_array_dtype_spellings_on_the_wire():
    """Canonical wire strings take the fast lookup; other spellings numpy parses are checked
    the same way (native/little order accepted, big-endian and unlisted dtypes refused)."""
    wp = codec.encode(m.Waypoints(waypoints=np.arange(40, dtype=np.float32).reshape(10, 4)))
    n = int.from_bytes(wp[:4], "little")

    def with_dtype(spelling) -> bytes:
        ref = msgpack.ExtType(codec.ARRAY_EXT, msgpack.packb([spelling, [10, 4], 0, 160]))
        head = msgpack.packb(msgpack.unpackb(wp[4 : 4 + n], ext_hook=lambda c, d: ref))
        return len(head).to_bytes(4, "little") + head + wp[4 + n :]

    for ok in ("<f4", "=f4", "float32", "f4"):
        out = codec.decode(with_dtype(ok), m.Waypoints)
        assert out.waypoints.dtype == np.float32 and out.waypoints[9, 3] == 39.0
    for bad in (">f4", "complex64", "O", 5, ["<f4"]):
        assert _kind(with_dtype(bad)) == "array"


def test_nested_and_non_contiguous_arrays():
    a = np.arange(24, dtype=np.int32).reshape(4, 6)[:, ::2]  # a strided view
    msg = m.PerceptionObjects(instances=a, instance_ids=[], matched_nodes=[])
    out = codec.decode(codec.encode(msg))
    assert out.instances.tobytes() == np.ascontiguousarray(a).tobytes()
    with pytest.raises(codec.CodecError) as e:
        codec.encode(m.ServiceStats(service="x", extra={"a": np.zeros(2, np.complex64)}))
    assert e.value.kind == "array"


def _with(payload: bytes, drop: tuple[str, ...] = (), **changes) -> bytes:
    """`payload` with header fields changed or dropped, as another build's writer sends it
    (array records are kept as they are)."""
    n = int.from_bytes(payload[:4], "little")
    head = msgpack.unpackb(payload[4 : 4 + n], ext_hook=msgpack.ExtType)
    head.update(changes)
    for key in drop:
        del head[key]
    b = msgpack.packb(head)
    return len(b).to_bytes(4, "little") + b + payload[4 + n :]


def test_an_older_reader_accepts_a_newer_minor_and_ignores_its_fields():
    newer = _with(
        codec.encode(m.IntentSelect(source="x", robot_id="r")),
        schema_version=[1, 3],
        priority=7,  # a field a later 1.x adds
    )
    out = codec.decode(newer)
    assert out.source == "x" and not hasattr(out, "priority")


def test_a_newer_reader_defaults_what_an_older_minor_lacks():
    g = m.Guidance(
        instances=np.zeros((60, 80), np.int32), instance_ids=[], distances=[], outlier=1.0
    )
    assert m.Guidance.schema_version == (1, 2)
    # written by a 1.0 build, before plan_error and heading_known existed
    older = _with(codec.encode(g), drop=("plan_error", "heading_known"), schema_version=[1, 0])
    out = codec.decode(older)
    assert isinstance(out, m.Guidance) and out.plan_error == "" and out.heading_known
    assert out.instances.shape == (60, 80)


def test_a_camera_frame_without_truth_and_a_1_0_frame_with_it():
    depth = np.ones((4, 6), np.float32)
    bare = codec.decode(codec.encode(m.CameraFrame(depth=depth, intrinsics=(1, 1, 3, 2))))
    assert bare.instances is None and bare.pose is None  # 1.1: RGB + depth only
    truth = m.CameraFrame(
        depth=depth, instances=np.zeros((4, 6), np.int32), intrinsics=(1, 1, 3, 2), pose=(1, 2, 3)
    )
    older = codec.decode(_with(codec.encode(truth), schema_version=[1, 0]))
    assert older.pose == (1, 2, 3) and older.instances.shape == (4, 6)
    with pytest.raises(ValueError, match="instances"):
        m.CameraFrame(depth=depth, instances=np.zeros((4, 5), np.int32), intrinsics=(1, 1, 3, 2))


def test_unknown_fields_of_the_same_minor_are_still_refused():
    same = _with(codec.encode(m.IntentSelect(source="x")), priority=7)
    assert _kind(same) == "validation"


def test_a_breaking_change_names_both_versions():
    newer_major = _with(codec.encode(m.IntentSelect(source="x")), schema_version=[2, 0])
    with pytest.raises(codec.CodecError) as e:
        codec.decode(newer_major)
    assert e.value.kind == "version"
    assert "IntentSelect 2.0" in str(e.value) and "IntentSelect 1.0" in str(e.value)
    assert "upgrade the older reader" in str(e.value)


def test_a_cached_array_record_is_still_checked_against_each_payload():
    """Array records are parsed once and cached by content; the check that the array lies
    inside the payload's buffer section must still run for every payload."""
    wp = codec.encode(samples()[7])
    assert codec.decode(wp).waypoints.shape == (10, 4)  # the record is cached now
    assert _kind(wp[:-8]) == "array"
    assert _kind(wp[:-160]) == "array"


def test_the_record_caches_stay_bounded():
    codec._PARSED.clear()
    codec._PACKED.clear()
    for n in range(codec._CACHE_MAX + 50):
        msg = m.Waypoints(waypoints=np.zeros((n + 1, 4), np.float32))
        assert codec.decode(codec.encode(msg)).waypoints.shape == (n + 1, 4)
    assert 0 < len(codec._PARSED) <= codec._CACHE_MAX
    assert 0 < len(codec._PACKED) <= codec._CACHE_MAX


@pytest.mark.parametrize("version", [[1, True], [True, 0], [1.0, 0], [1, 0, 0], "1.0"])
def test_a_version_that_only_compares_equal_is_refused(version):
    """`[1, True] == [1, 1]` in Python: the fast path for this build's own version must not
    let a version of the wrong types through."""
    payload = _with(codec.encode(m.IntentSelect(source="x")), schema_version=version)
    assert _kind(payload) == "version"
