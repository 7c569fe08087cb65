"""Version 2 scene -> MJCF text and its in-memory texture assets.

Floors and ceilings are one box per room (all with the shared floor / ceiling ids), so each
room can wear its own bank pattern; building parts and objects are "inst<ID>_<k>" geoms with a
material each. Materials map the texture onto each box face (texuniform false): in MuJoCo 4
that gives every face the whole image, so no face shows streaks whatever the box orientation.
"""

from __future__ import annotations

import re

from services.sim.mjcf import _f, header, object_geoms, robot_and_actuators
from services.sim.shapes import Scene
from services.sim.sim_config import SimConfig
from services.sim.textures import BANK_PREFIX, texture_assets

FLOOR_RGBA = "0.8 0.72 0.62 1"
CEILING_RGBA = "1 1 1 1"
TILE = 1.2  # metres per repeat of a floor or ceiling pattern
_MATERIAL = re.compile(r"^m_(?P<tex>[a-z]+\d+)(?:_r(?P<rx>\d+)x(?P<ry>\d+))?$")


def _surface_material(seed: int, k: int, w: float, h: float, salt: int) -> str:
    from services.sim.textures import bank_index

    rx, ry = max(1, round(w / TILE)), max(1, round(h / TILE))
    return f"m_{BANK_PREFIX}{bank_index(seed, k, salt)}_r{rx}x{ry}"


def _surfaces(scene: Scene) -> list[str]:
    """Per-room floor and ceiling boxes; they reach under the walls to the wall centre lines."""
    lines = []
    top = scene.wall_height + 0.01
    for k, room in enumerate(scene.rooms):
        b = room.bounds
        cx, cy = b.center
        size = _f(b.width / 2, b.height / 2, 0.01)
        for name, z, rgba, salt in (
            ("floor", -0.01, FLOOR_RGBA, 1),
            ("ceiling", top, CEILING_RGBA, 2),
        ):
            mat = _surface_material(scene.seed, k, b.width, b.height, salt)
            lines.append(
                f'    <geom name="{name}_{k}" type="box" pos="{_f(cx, cy, z)}" size="{size}" rgba="{rgba}" material="{mat}" contype="0" conaffinity="0"/>'
            )
    return lines


def _materials(body: list[str]) -> list[str]:
    """<asset> lines for every material the geom lines use."""
    names = sorted(set(re.findall(r'material="([^"]+)"', "\n".join(body))))
    textures, mats = set(), []
    for name in names:
        m = _MATERIAL.match(name)
        if m is None:
            raise ValueError(f"material {name!r} is not m_<texture>[_r<x>x<y>]")
        textures.add(m["tex"])
        rep = f"{m['rx']} {m['ry']}" if m["rx"] else "1 1"
        mats.append(
            f'    <material name="{name}" texture="{m["tex"]}" texrepeat="{rep}" texuniform="false" specular="0.1"/>'
        )
    texs = [f'    <texture name="{t}" type="2d" file="{t}.png"/>' for t in sorted(textures)]
    return ["  <asset>", *texs, *mats, "  </asset>"]


def scene_to_mjcf_v2(scene: Scene, cfg: SimConfig) -> str:
    body = [*_surfaces(scene), *object_geoms(scene.building), *object_geoms(scene.objects)]
    lines = [
        *header(scene, cfg),
        *_materials(body),
        "  <worldbody>",
        # lit by the camera's headlight alone, as the segmenter and the place vocabulary were
        # trained (a directional light once reached only frames drawn after a reset)
        *body,
        *robot_and_actuators(cfg),
    ]
    return "\n".join(lines)


def texture_names(scene: Scene) -> set[str]:
    body = [*_surfaces(scene), *object_geoms(scene.building), *object_geoms(scene.objects)]
    return {
        m["tex"]
        for n in re.findall(r'material="([^"]+)"', "\n".join(body))
        if (m := _MATERIAL.match(n))
    }


def scene_assets_v2(scene: Scene) -> dict[str, bytes]:
    return texture_assets(scene.seed, texture_names(scene))
