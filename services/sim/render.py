"""Offscreen MuJoCo rendering: rgb uint8, metric z-depth float32 and instance ids int32.

Colour and depth come from one render pass, segmentation from a second; when the caller does
not want colour, depth is read from the segmentation pass alone (the depth buffer is the same
bit for bit, tests/sim/test_render_fast.py), which halves the rendering. Geoms whose bounding
sphere lies wholly outside the camera's view are left out of the scene before it is drawn
(`FrustumCull`): llvmpipe pays about 25 us per geom drawn whatever it covers, and an image
never shows what lies outside the frustum, so the frames stay the same bit for bit. The GL backend is
MUJOCO_GL when set; otherwise EGL, then OSMesa, probed once in a child process (PyOpenGL fixes
its platform at first import, so a failed EGL attempt cannot fall back inside this process).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np

BACKENDS = ("egl", "osmesa")
_PROBE = "import mujoco; from mujoco.{b} import GLContext; c = GLContext(8, 8); c.make_current(); c.free()"


class RenderBackendError(RuntimeError):
    pass


def select_gl_backend() -> str:
    """Pick and export MUJOCO_GL before mujoco is imported; raise with what to install if none works."""
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        return chosen
    errors = []
    for b in BACKENDS:
        env = {**os.environ, "MUJOCO_GL": b, "PYOPENGL_PLATFORM": b}
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE.format(b=b)],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        if proc.returncode == 0:
            os.environ["MUJOCO_GL"] = b
            os.environ.setdefault("PYOPENGL_PLATFORM", b)
            return b
        errors.append(
            f"{b}: {proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else 'failed'}"
        )
    raise RenderBackendError(
        "no offscreen OpenGL backend works (" + "; ".join(errors) + "). Install Mesa EGL "
        "(apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) or OSMesa (libosmesa6), or set MUJOCO_GL."
    )


if "mujoco" not in sys.modules:
    select_gl_backend()
import mujoco  # noqa: E402


def instance_table(model: mujoco.MjModel) -> np.ndarray:
    """Model geom id -> instance id, from the geom names written by services.sim.mjcf."""
    from services.sim.shapes import CEILING_ID, DOOR_FRAME_ID, FLOOR_ID, NOTHING_ID, WALL_ID

    fixed = {"floor": FLOOR_ID, "ceiling": CEILING_ID, "wall": WALL_ID, "door": DOOR_FRAME_ID}
    table = np.full(model.ngeom, NOTHING_ID, dtype=np.int32)
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name.startswith("inst"):
            table[g] = int(name[4:].split("_")[0])
        else:
            table[g] = fixed.get(name.split("_")[0], NOTHING_ID)
    return table


class FrustumCull:
    """Which model geoms a fixed camera cannot see: bounding sphere (`geom_rbound`, plus a
    margin) wholly behind the near plane or outside a side plane of the view frustum. Planes
    (rbound 0, infinite) are always drawn. `hidden` is the geom group the culled geoms are
    moved to while the scene is built; it holds no geom of the model and the renderer's
    option hides it."""

    MARGIN = 0.1  # m added to every bounding radius: culling stays conservative

    def __init__(self, model: mujoco.MjModel, camera: int, aspect: float, hidden: int) -> None:
        self.camera, self.hidden = camera, hidden
        self.groups = model.geom_group.copy()
        self.radius = model.geom_rbound + self.MARGIN
        self.always = model.geom_rbound <= 0.0
        half_y = math.radians(float(model.cam_fovy[camera])) / 2
        half_x = math.atan(math.tan(half_y) * aspect)
        self._cos_x, self._sin_x = math.cos(half_x), math.sin(half_x)
        self._cos_y, self._sin_y = math.cos(half_y), math.sin(half_y)
        self.near = float(model.vis.map.znear * model.stat.extent)

    def outside(self, data: mujoco.MjData) -> np.ndarray:
        """(ngeom,) bool: geoms wholly outside the camera's view at `data`'s state."""
        rel = data.geom_xpos - data.cam_xpos[self.camera]
        p = rel @ data.cam_xmat[self.camera].reshape(3, 3)  # camera frame: x right, y up, -z ahead
        x, y, ahead = p[:, 0], p[:, 1], -p[:, 2]
        r = self.radius
        out = ahead + r < self.near
        out |= x * self._cos_x - ahead * self._sin_x > r
        out |= -x * self._cos_x - ahead * self._sin_x > r
        out |= y * self._cos_y - ahead * self._sin_y > r
        out |= -y * self._cos_y - ahead * self._sin_y > r
        out &= ~self.always
        return out


class Renderer:
    """Renders the model's camera `camera` at a pose set by `set_camera`."""

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int,
        height: int,
        camera: str = "eye",
        hidden_groups: tuple[int, ...] = (3,),
        cull: bool = True,
    ):
        if model.vis.global_.offwidth < width or model.vis.global_.offheight < height:
            raise ValueError(
                f"render size {width}x{height} exceeds the model offscreen buffer; set <visual><global offwidth offheight>"
            )
        self.model, self.width, self.height = model, width, height
        try:
            self._gl = mujoco.GLContext(width, height)
            self._gl.make_current()
        except Exception as e:  # the backend fixed at mujoco import cannot open a context
            raise RenderBackendError(
                f"MuJoCo cannot open an offscreen GL context with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} ({e}); "
                "set MUJOCO_GL=egl (or osmesa), or import services.sim.render before mujoco"
            ) from e
        self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        # Reversed depth keeps float precision far from the camera.
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=model.ngeom + 10)
        self._opt = mujoco.MjvOption()
        for g in hidden_groups:
            self._opt.geomgroup[g] = 0
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._table = instance_table(model)
        self._scene_geom_to_instance: np.ndarray | None = None
        extent = model.stat.extent
        self._near, self._far = model.vis.map.znear * extent, model.vis.map.zfar * extent
        self._cull = self._frustum_cull(width / height) if cull else None
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)
        self._raw = np.empty((height, width), dtype=np.float32)
        self._seg = np.empty((height, width, 3), dtype=np.uint8)

    def _frustum_cull(self, aspect: float) -> FrustumCull | None:
        """Culling when the scene's drawn geoms are model geoms in model order (the id lookup
        then follows from which are culled) and a geom group is free to hide them in; None
        (draw everything) otherwise."""
        used = set(self.model.geom_group.tolist())
        free = [g for g in range(mujoco.mjNGROUP) if g not in used]
        if not free:
            return None
        data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, data)
        self._build_scene(data)
        drawn = []
        for i in range(self._scene.ngeom):
            g = self._scene.geoms[i]
            if g.objtype != mujoco.mjtObj.mjOBJ_GEOM:
                return None
            drawn.append(g.objid)
        if drawn != sorted(set(drawn)):
            return None
        self._drawn = np.zeros(self.model.ngeom, dtype=bool)
        self._drawn[drawn] = True
        self._opt.geomgroup[free[0]] = 0
        return FrustumCull(self.model, self._cam.fixedcamid, aspect, free[0])

    def _build_scene(self, data: mujoco.MjData) -> None:
        cat = mujoco.mjtCatBit.mjCAT_ALL
        mujoco.mjv_updateScene(self.model, data, self._opt, None, self._cam, cat, self._scene)

    def _update_scene(self, data: mujoco.MjData) -> None:
        """Build the scene to draw, without the geoms the camera cannot see when culling."""
        cull = self._cull
        if cull is None:
            self._build_scene(data)
            return
        out = cull.outside(data)
        self.model.geom_group[out] = cull.hidden
        try:
            self._build_scene(data)
        finally:
            self.model.geom_group[out] = cull.groups[out]
        visible = np.flatnonzero(self._drawn & ~out)
        if len(visible) == self._scene.ngeom:
            lut = np.zeros(len(visible) + 1, dtype=np.int32)
            lut[1:] = self._table[visible]
            self._scene_geom_to_instance = lut
        else:  # the scene holds something unforeseen: read its geoms one by one
            self._scene_geom_to_instance = None

    def _segment_lookup(self) -> np.ndarray:
        """Scene geom index + 1 -> instance id; the scene's geom order only changes with ngeom."""
        n = self._scene.ngeom
        if self._scene_geom_to_instance is None or len(self._scene_geom_to_instance) != n + 1:
            lut = np.zeros(n + 1, dtype=np.int32)
            for i in range(n):
                g = self._scene.geoms[i]
                if g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                    lut[i + 1] = self._table[g.objid]
            self._scene_geom_to_instance = lut
        return self._scene_geom_to_instance

    def render(
        self, data: mujoco.MjData, rgb: bool = True
    ) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """(rgb (H,W,3) uint8 or None when `rgb` is False, z-depth (H,W) float32 metres,
        instances (H,W) int32), row 0 = top."""
        self._gl.make_current()
        self._update_scene(data)
        if rgb:
            self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
            self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
            mujoco.mjr_render(self._rect, self._scene, self._ctx)
            mujoco.mjr_readPixels(self._rgb, self._raw, self._rect, self._ctx)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        # Without colour the segmentation pass gives the depth: the same geometry rasterised
        # the same way. llvmpipe at 320x240: 2.7 ms for this pass, 3.1 (version 1 scenes) to
        # 8.5 ms (version 2, textured) for the colour pass.
        mujoco.mjr_readPixels(self._seg, None if rgb else self._raw, self._rect, self._ctx)
        # ZEROFAR: raw = near * (far - z) / (z * (far - near)) -> z = near * far / (raw * (far - near) + near);
        # float32 throughout, evaluated in this order (the benchmark's depth bits depend on it).
        depth = np.multiply(self._raw[::-1], self._far - self._near)
        depth += self._near
        np.divide(self._near * self._far, depth, out=depth)
        return (self._rgb[::-1].copy() if rgb else None), depth, self._instances()

    def _instances(self) -> np.ndarray:
        """Instance ids from the id colours: r + g << 8 + b << 16 is the scene geom index + 1.
        Built in intp, the index type `take` uses without a conversion copy (0.47 -> 0.24 ms
        a 320x240 frame against int32 arithmetic, clip and fancy indexing)."""
        s = self._seg[::-1]
        index = s[..., 0].astype(np.intp)
        index |= s[..., 1].astype(np.intp) << 8
        index |= s[..., 2].astype(np.intp) << 16
        lut = self._segment_lookup()
        np.minimum(index, len(lut) - 1, out=index)  # ids are >= 0: no lower clip needed
        return lut.take(index)

    def close(self) -> None:
        if self._ctx is not None:
            self._ctx.free()
            self._gl.free()
            self._ctx = None
