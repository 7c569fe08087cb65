"""Top-down PNG of a scene: walls, doors, objects with ids, and per-task teach route, start and
goal; and a contact sheet of many scenes with their template names."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.patches as mpatches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

from services.sim.shapes import Scene  # noqa: E402

TASK_COLOURS = {
    "imitate": "tab:blue",
    "alt_goal": "tab:orange",
    "shortcut": "tab:green",
    "reverse": "tab:red",
    "opposite": "tab:purple",
}

PART_COLOURS = {"door": "saddlebrown", "door_frame": "peru", "window": "deepskyblue"}


def draw_layout(ax, scene: Scene, goal_object: int | None = None, labels: bool = True) -> None:
    """Rooms, walls, doors and objects with their ids onto `ax` (the goal object outlined in
    red); `labels` adds room names and object categories. Callers add layers on top."""
    for room in scene.rooms:
        r = room.bounds
        shade = "0.96" if room.name in scene.hall_rooms else "0.9"
        ax.add_patch(mpatches.Rectangle((r.xmin, r.ymin), r.width, r.height, color=shade, zorder=0))
        if labels:
            ax.text(r.xmin + 0.15, r.ymax - 0.3, room.name, fontsize=7, color="0.5")
    for w in scene.walls:
        ax.add_patch(mpatches.Rectangle((w.xmin, w.ymin), w.width, w.height, color="0.1", zorder=2))
    for door in scene.doors:
        x, y = door.center
        dx, dy = (door.width / 2, 0.0) if door.axis == "x" else (0.0, door.width / 2)
        ax.plot([x - dx, x + dx], [y - dy, y + dy], color="saddlebrown", lw=3, zorder=3)
    for part in scene.building:  # version 2: door leaves, jambs, windows (walls are drawn above)
        if part.category in PART_COLOURS:
            fp = part.footprint()
            ax.add_patch(
                mpatches.Rectangle(
                    (fp.xmin, fp.ymin),
                    fp.width,
                    fp.height,
                    color=PART_COLOURS[part.category],
                    zorder=3,
                )
            )
    for obj in scene.objects:
        fp, goal = obj.footprint(), obj.id == goal_object
        ax.add_patch(
            mpatches.Rectangle(
                (fp.xmin, fp.ymin),
                fp.width,
                fp.height,
                fc=obj.geoms[0].rgba[:3],
                ec="red" if goal else "0.3",
                lw=2.5 if goal else 0.5,
                alpha=0.8,
                zorder=4,
            )
        )
        ax.text(*obj.position, str(obj.id), fontsize=6, ha="center", va="center", zorder=5)
        if labels:
            x, y = obj.position
            ax.text(x, y - 0.18, obj.category, fontsize=4, ha="center", va="center", zorder=5)


def draw_scene(
    scene: Scene, episodes: Sequence[object] = (), path: str | Path = "scene.png"
) -> Path:
    """Write the PNG; `episodes` are services.sim.episodes.Episode (duck typed to avoid a cycle)."""
    b = scene.bounds
    fig, ax = plt.subplots(figsize=(max(6.0, b.width * 0.7), max(4.0, b.height * 0.7)), dpi=110)
    draw_layout(ax, scene)
    for ep in episodes:
        col = TASK_COLOURS.get(ep.task, "k")
        route = ep.teach_route
        ax.plot(
            route[:, 0],
            route[:, 1],
            color=col,
            lw=1.2,
            alpha=0.8,
            zorder=6,
            label=f"{ep.task} teach",
        )
        x, y, yaw = ep.start_pose
        ax.plot(x, y, "o", color=col, ms=6, zorder=7)
        ax.arrow(x, y, 0.5 * math.cos(yaw), 0.5 * math.sin(yaw), color=col, width=0.03, zorder=7)
        ax.plot(*ep.goal_xy, "*", color=col, ms=12, mec="k", zorder=7)
    ax.set_xlim(b.xmin - 0.3, b.xmax + 0.3)
    ax.set_ylim(b.ymin - 0.3, b.ymax + 0.3)
    ax.set_aspect("equal")
    ax.set_title(
        f"scene {scene.seed} v{scene.version} {scene.template} ({len(scene.objects)} objects{', symmetric' if scene.symmetric else ''})",
        fontsize=9,
    )
    if episodes:
        ax.legend(fontsize=6, loc="upper right")
    out = Path(path)
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out


def draw_sheet(scenes: Sequence[Scene], path: str | Path, columns: int = 4) -> Path:
    """One PNG with every scene drawn top-down in a grid, titled seed, template and counts."""
    rows = math.ceil(len(scenes) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.6 * rows), dpi=100)
    flat = list(axes.flat) if hasattr(axes, "flat") else [axes]
    for ax, scene in zip(flat, scenes, strict=False):
        draw_layout(ax, scene, labels=False)
        b = scene.bounds
        ax.set_xlim(b.xmin - 0.3, b.xmax + 0.3)
        ax.set_ylim(b.ymin - 0.3, b.ymax + 0.3)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(
            f"{scene.seed} v{scene.version} {scene.template}{' (mirrored)' if scene.symmetric else ''}\n"
            f"{len(scene.rooms)} rooms, {len(scene.objects)} objects, {len(scene.building)} building parts",
            fontsize=8,
        )
    for ax in flat[len(scenes) :]:
        ax.axis("off")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    plt.close(fig)
    return out
