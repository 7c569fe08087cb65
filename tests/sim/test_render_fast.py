"""Rendering without colour (one segmentation pass) gives the same depth and instances, bit
for bit, as the two-pass render and as the original per-channel post-processing."""

from __future__ import annotations

import numpy as np
import pytest

from services.sim.render import Renderer, mujoco
from services.sim.scene import generate_scene
from services.sim.world import Simulator


def two_pass_reference(r: Renderer) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The render as it was before the single-pass option: colour + depth pass, segmentation
    pass, per-channel int32 id decoding. Uses the scene `r` last updated."""
    rgb = np.empty_like(r._rgb)
    raw = np.empty_like(r._raw)
    seg = np.empty_like(r._seg)
    r._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
    r._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
    mujoco.mjr_render(r._rect, r._scene, r._ctx)
    mujoco.mjr_readPixels(rgb, raw, r._rect, r._ctx)
    r._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
    r._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
    mujoco.mjr_render(r._rect, r._scene, r._ctx)
    mujoco.mjr_readPixels(seg, None, r._rect, r._ctx)
    depth = (r._near * r._far) / (raw[::-1] * (r._far - r._near) + r._near)
    s = seg[::-1].astype(np.int32)
    index = s[..., 0] + (s[..., 1] << 8) + (s[..., 2] << 16)
    lut = r._segment_lookup()
    instances = lut[np.clip(index, 0, len(lut) - 1)]
    return rgb[::-1].copy(), depth.astype(np.float32), instances


@pytest.mark.parametrize("version", [1, 2])
def test_depth_and_instances_without_colour_are_identical(version):
    scene = generate_scene(100001, version)
    sim = Simulator(scene)
    try:
        sim.reset((*scene.rooms[0].bounds.center, 0.0))
        checked = 0
        for _ in range(12):
            sim.step(0.3, 0.5, 0.25)
            fast = sim.render(rgb=False)
            full = sim.render()
            ref_rgb, ref_depth, ref_inst = two_pass_reference(sim._renderer)
            assert fast.rgb is None
            for obs in (fast, full):
                assert obs.depth.dtype == np.float32 and obs.instances.dtype == np.int32
                assert obs.depth.flags.c_contiguous and obs.instances.flags.c_contiguous
                assert np.array_equal(obs.depth.view(np.uint32), ref_depth.view(np.uint32))
                assert np.array_equal(obs.instances, ref_inst)
            assert np.array_equal(full.rgb, ref_rgb)
            checked += len(np.unique(ref_inst)) > 3
        assert checked > 0  # the frames saw objects, not only floor and walls
    finally:
        sim.close()


def test_frames_are_not_shared_between_renders():
    """Messages keep their arrays: a later render must not overwrite an earlier frame's."""
    scene = generate_scene(3)
    sim = Simulator(scene)
    try:
        sim.reset((*scene.rooms[0].bounds.center, 0.0))
        a = sim.render(rgb=False)
        depth, inst = a.depth.copy(), a.instances.copy()
        sim.step(0.0, 1.5, 0.5)
        b = sim.render(rgb=False)
        assert not np.array_equal(b.depth, depth)
        assert np.array_equal(a.depth, depth) and np.array_equal(a.instances, inst)
    finally:
        sim.close()


@pytest.mark.parametrize("version", [1, 2])
def test_frustum_culling_changes_no_pixel(version):
    """Leaving out the geoms outside the view gives the same colour, depth and ids, bit for
    bit, as drawing every geom, at both camera heights; and it does leave geoms out."""
    scene = generate_scene(100007, version)
    sim = Simulator(scene)
    ref = None
    rng = np.random.default_rng(0)
    try:
        sim.render(rgb=False)
        assert sim._renderer._cull is not None
        ref = Renderer(sim.model, sim.cfg.width, sim.cfg.height, cull=False)
        assert ref._cull is None
        drawn = []
        for room in scene.rooms[:4]:
            for height in (None, 1.3):
                c = room.bounds.center
                pose = (c[0] + rng.uniform(-0.5, 0.5), c[1], rng.uniform(-np.pi, np.pi))
                colour = height is None
                fast = sim.render(pose, camera_height=height, rgb=colour)
                drawn.append(sim._renderer._scene.ngeom)
                rgb, depth, inst = ref.render(sim.data, colour)
                assert ref._scene.ngeom == sim._renderer._drawn.sum()
                assert np.array_equal(fast.depth.view(np.uint32), depth.view(np.uint32))
                assert np.array_equal(fast.instances, inst)
                assert (rgb is None) == (fast.rgb is None)
                assert rgb is None or np.array_equal(fast.rgb, rgb)
        assert min(drawn) < sim._renderer._drawn.sum()  # something was culled
    finally:
        if ref is not None:
            ref.close()
        sim.close()


def test_culled_scene_ids_fall_back_to_reading_each_geom():
    """Should the scene hold other than the predicted geoms, ids come from its geoms."""
    scene = generate_scene(100007, 2)
    sim = Simulator(scene)
    try:
        a = sim.render(rgb=False)
        r = sim._renderer
        in_view = np.flatnonzero(r._drawn & ~r._cull.outside(sim.data))
        seen = [g for g in in_view if r._table[g] in set(np.unique(a.instances).tolist())]
        assert len(set(r._table[seen].tolist())) > 3
        r._drawn = r._drawn.copy()
        r._drawn[seen[0]] = False  # the prediction now misses a geom in view
        b = sim.render(rgb=False)
        assert (r._drawn & ~r._cull.outside(sim.data)).sum() != r._scene.ngeom
        assert np.array_equal(a.instances, b.instances)
    finally:
        sim.close()
