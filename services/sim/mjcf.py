"""Scene -> MJCF text. Geom names carry instance ids ("inst<ID>_<k>", "wall_<k>", ...).

The version 1 model is written here; version 2 (textures, HM3D-like instances) in mjcf_v2,
which shares the header, object geoms and robot written by the helpers below.
"""

from __future__ import annotations

from services.sim.shapes import Scene, SceneObject
from services.sim.sim_config import SimConfig

ROBOT_GROUP = 3  # hidden from the robot's own camera
WALL_RGBA = "0.86 0.84 0.80 1"
FLOOR_RGBA = "0.55 0.5 0.45 1"
CEILING_RGBA = "0.95 0.95 0.95 1"
DOOR_RGBA = "0.45 0.3 0.2 1"


def _f(*v: float) -> str:
    return " ".join(f"{x:.5g}" for x in v)


def geom_size(kind: str, size: tuple[float, float, float]) -> str:
    """MJCF size attribute: boxes take 3 half extents, cylinders 2, spheres 1."""
    if kind == "box":
        return _f(*size)
    return _f(size[0], size[1]) if kind == "cylinder" else _f(size[0])


def header(scene: Scene, cfg: SimConfig) -> list[str]:
    """Model options, visual settings and geom defaults, up to and including </default>."""
    b = scene.bounds
    cx, cy = b.center
    return [
        f'<mujoco model="apartment_{scene.seed}">',
        '  <compiler angle="radian"/>',
        f'  <option timestep="{cfg.physics_dt}" integrator="implicitfast" gravity="0 0 0"/>',
        "  <visual>",
        f'    <global offwidth="{cfg.width}" offheight="{cfg.height}"/>',
        f'    <map znear="{cfg.znear / cfg.extent:.6g}" zfar="{cfg.zfar / cfg.extent:.6g}"/>',
        '    <quality shadowsize="0" offsamples="0"/>',
        '    <headlight ambient="0.45 0.45 0.45" diffuse="0.35 0.35 0.35" specular="0 0 0"/>',
        "  </visual>",
        f'  <statistic extent="{cfg.extent}" center="{_f(cx, cy, 1.0)}"/>',
        "  <default>",
        # condim 1: frictionless contacts are normal-only; condim 3 with zero friction made the
        # solver degenerate in wall corners and shot the robot away at ~1000 m/s.
        '    <geom contype="1" conaffinity="1" condim="1" friction="0.0 0 0" solref="0.005 1" solimp="0.95 0.99 0.001"/>',
        "  </default>",
    ]


def light(scene: Scene) -> str:
    cx, cy = scene.bounds.center
    return f'    <light directional="true" castshadow="false" pos="{_f(cx, cy, 5)}" dir="0.3 0.2 -1" diffuse="0.5 0.5 0.5"/>'


def object_geoms(objects: list[SceneObject]) -> list[str]:
    """One geom line per primitive, named "inst<ID>_<k>" (the renderer maps names to ids)."""
    lines = []
    for obj in objects:
        for k, g in enumerate(obj.geoms):
            mat = f' material="{g.material}"' if g.material else ""
            lines.append(
                f'    <geom name="inst{obj.id}_{k}" type="{g.kind}" pos="{_f(*g.pos)}" size="{geom_size(g.kind, g.size)}" rgba="{_f(*g.rgba)}"{mat}/>'
            )
    return lines


def robot_and_actuators(cfg: SimConfig) -> list[str]:
    """The robot body, the camera, the base actuators and the closing tags."""
    r = cfg.robot_radius
    return [
        '    <body name="robot" pos="0 0 0">',
        '      <joint name="rx" type="slide" axis="1 0 0"/>',
        '      <joint name="ry" type="slide" axis="0 1 0"/>',
        '      <joint name="ryaw" type="hinge" axis="0 0 1"/>',
        f'      <geom name="robot" type="cylinder" size="{r} 0.15" pos="0 0 0.18" mass="10" group="{ROBOT_GROUP}" rgba="0.2 0.2 0.8 1"/>',
        "    </body>",
        f'    <camera name="eye" pos="0 0 1" xyaxes="0 -1 0 0 0 1" fovy="{cfg.vfov_deg:.6f}"/>',
        "  </worldbody>",
        "  <actuator>",
        f'    <velocity name="vx" joint="rx" kv="400" forcerange="{-cfg.max_force} {cfg.max_force}" forcelimited="true"/>',
        f'    <velocity name="vy" joint="ry" kv="400" forcerange="{-cfg.max_force} {cfg.max_force}" forcelimited="true"/>',
        '    <velocity name="vyaw" joint="ryaw" kv="50" forcerange="-500 500" forcelimited="true"/>',
        "  </actuator>",
        "</mujoco>",
    ]


def scene_to_mjcf(scene: Scene, cfg: SimConfig) -> str:
    """MJCF text of `scene`; version 2 scenes also need `scene_assets(scene)` (their textures)."""
    if scene.version != 1:
        from services.sim.mjcf_v2 import scene_to_mjcf_v2

        return scene_to_mjcf_v2(scene, cfg)
    b = scene.bounds
    cx, cy = b.center
    hx, hy = b.width / 2 + 0.5, b.height / 2 + 0.5
    lines = [
        *header(scene, cfg),
        "  <worldbody>",
        light(scene),
        f'    <geom name="floor" type="box" pos="{_f(cx, cy, -0.01)}" size="{_f(hx, hy, 0.01)}" rgba="{FLOOR_RGBA}" contype="0" conaffinity="0"/>',
        f'    <geom name="ceiling" type="box" pos="{_f(cx, cy, scene.wall_height + 0.01)}" size="{_f(hx, hy, 0.01)}" rgba="{CEILING_RGBA}" contype="0" conaffinity="0"/>',
    ]
    h = scene.wall_height / 2
    for k, w in enumerate(scene.walls):
        lines.append(
            f'    <geom name="wall_{k}" type="box" pos="{_f(*w.center, h)}" size="{_f(w.width / 2, w.height / 2, h)}" rgba="{WALL_RGBA}"/>'
        )
    lintel_h = (scene.wall_height - scene.door_height) / 2
    t = scene.wall_thickness / 2
    for k, d in enumerate(scene.doors):
        sx, sy = (d.width / 2, t) if d.axis == "x" else (t, d.width / 2)
        z = scene.door_height + lintel_h
        lines.append(
            f'    <geom name="door_{k}" type="box" pos="{_f(*d.center, z)}" size="{_f(sx, sy, lintel_h)}" rgba="{DOOR_RGBA}" contype="0" conaffinity="0"/>'
        )
    lines += object_geoms(scene.objects)
    lines += robot_and_actuators(cfg)
    return "\n".join(lines)


def scene_assets(scene: Scene) -> dict[str, bytes]:
    """In-memory files the MJCF of `scene` refers to (textures; none for version 1)."""
    if scene.version == 1:
        return {}
    from services.sim.mjcf_v2 import scene_assets_v2

    return scene_assets_v2(scene)
