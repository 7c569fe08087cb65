"""Top-down picture of one closed-loop episode: the scene, the teach route, start and goal,
the robot's trajectory coloured by time and the intent it was given every few steps."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from evaluation.metrics import spl  # noqa: E402
from services.sim.view import draw_layout  # noqa: E402

if TYPE_CHECKING:
    from evaluation.episode import EpisodeResult
    from services.sim.episodes import Episode
    from services.sim.shapes import Scene


def _draw_map(ax, topo) -> None:
    """Topological-map nodes and edges (duck-typed shared.topomap.TopoMap)."""
    xy = np.asarray(topo.node_point)[:, :2]
    seg = np.stack([xy[topo.edge_src], xy[topo.edge_dst]], axis=1)
    ax.add_collection(LineCollection(seg, colors="tab:cyan", lw=0.3, alpha=0.4, zorder=5))
    ax.scatter(xy[:, 0], xy[:, 1], s=3, c="tab:cyan", alpha=0.6, zorder=5, label="map nodes")


def plot_trajectory(
    scene: Scene,
    episode: Episode,
    result: EpisodeResult,
    out_png: str | Path,
    map_topo=None,
    intent_every: int = 5,
) -> Path:
    """Write the PNG. `result` must have been run with record=True (it needs the trajectory)."""
    if not result.trajectory:
        raise ValueError(
            f"episode {result.episode_id} has no trajectory; run it with record=True to plot it"
        )
    b = scene.bounds
    fig, ax = plt.subplots(figsize=(max(6.0, b.width * 0.8), max(4.5, b.height * 0.8)), dpi=120)
    draw_layout(ax, scene, episode.goal_object, labels=False)
    if map_topo is not None:
        _draw_map(ax, map_topo)
    route = np.asarray(episode.teach_route)
    # wide and pale under the trajectory, so a robot that follows it does not hide it
    ax.plot(
        route[:, 0], route[:, 1], color="tab:blue", lw=6, alpha=0.25, zorder=6, label="teach route"
    )

    poses = np.array([s.pose for s in result.trajectory])  # (T, 3) pose before each step
    seg = np.stack([poses[:-1, :2], poses[1:, :2]], axis=1)
    lc = LineCollection(seg, cmap="viridis", lw=2.5, zorder=7)
    lc.set_array(np.arange(len(seg)))
    ax.add_collection(lc)
    fig.colorbar(lc, ax=ax, fraction=0.03, pad=0.02, label="step")
    ax.plot(*poses[-1, :2], "X", color="tab:purple", ms=9, mec="k", zorder=9, label="end")

    # intent is (cos, sin) in the robot frame: its world direction is yaw + its angle
    for i in range(0, len(poses), max(1, intent_every)):
        rec = result.trajectory[i]
        if not rec.intent_valid:
            continue
        ang = poses[i, 2] + math.atan2(rec.intent[1], rec.intent[0])
        ax.arrow(
            *poses[i, :2],
            0.45 * math.cos(ang),
            0.45 * math.sin(ang),
            width=0.025,
            color="tab:orange",
            zorder=8,
        )
    ax.plot([], [], color="tab:orange", lw=2, label=f"intent (every {intent_every} steps)")

    x, y, yaw = episode.start_pose
    ax.arrow(x, y, 0.6 * math.cos(yaw), 0.6 * math.sin(yaw), width=0.05, color="black", zorder=9)
    ax.plot(x, y, "o", color="black", ms=7, zorder=9, label="start")
    ax.plot(
        *episode.goal_xy,
        "*",
        color="red",
        ms=16,
        mec="k",
        zorder=9,
        label=f"goal object {episode.goal_object}",
    )

    score = spl([result.success], [result.shortest], [result.travelled])
    verdict = "SUCCESS" if result.success else "FAIL"
    ax.set_title(
        f"{result.method} · {result.experiment or result.task} · {result.episode_id} — {verdict}, "
        f"SPL {100 * score:.1f}, {result.steps} steps, {result.travelled:.1f} m "
        f"(shortest {result.shortest:.1f} m)",
        fontsize=9,
    )
    ax.set_xlim(b.xmin - 0.3, b.xmax + 0.3)
    ax.set_ylim(b.ymin - 0.3, b.ymax + 0.3)
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="upper right", framealpha=0.85)
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out
