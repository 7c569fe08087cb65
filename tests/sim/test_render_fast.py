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
