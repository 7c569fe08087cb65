"""Top-down drawing of a TopoMap: intra-image edges, weight-0 same-object links, node points
coloured by object, map camera poses; the scene's walls underneath when the sim can rebuild
the scene from the map's seed."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from shared.topomap import TopoMap  # noqa: E402


def _walls(ax, seed: int, version: int) -> bool:
    import matplotlib.patches as mpatches

    from services.sim.scene import generate_scene

    scene = generate_scene(seed, version)
    for w in scene.walls:
        ax.add_patch(mpatches.Rectangle((w.xmin, w.ymin), w.width, w.height, color="0.2", zorder=0))
    return True


def draw_map(
    topo: TopoMap, path: str | Path, *, scene_version: int, with_scene: bool = True
) -> Path:
    """The graph over a top-down view; `with_scene`: the walls of the map's scene, rebuilt
    from its seed by the generator of `scene_version` (the caller decides it: a map made
    before maps recorded theirs says 0)."""
    fig, ax = plt.subplots(figsize=(8, 8), dpi=110)
    scene = with_scene and _walls(ax, topo.scene_seed, scene_version)
    xy = topo.node_point[:, :2]
    seg = np.stack([xy[topo.edge_src], xy[topo.edge_dst]], axis=1)
    zero = topo.edge_weight == 0
    ax.add_collection(
        LineCollection(seg[~zero], colors="tab:blue", linewidths=0.4, alpha=0.4, zorder=1)
    )
    ax.add_collection(
        LineCollection(seg[zero], colors="tab:red", linewidths=0.8, alpha=0.6, zorder=2)
    )
    ax.scatter(xy[:, 0], xy[:, 1], c=topo.node_instance % 20, cmap="tab20", s=6, zorder=3)
    p = topo.image_poses
    ax.quiver(
        p[:, 0],
        p[:, 1],
        np.cos(p[:, 2]),
        np.sin(p[:, 2]),
        color="k",
        scale=40,
        width=0.002,
        zorder=4,
    )
    ax.set_aspect("equal")
    ax.autoscale()
    ax.set_title(
        f"map {Path(topo.source).name or '(memory)'}: {topo.num_nodes} nodes, {int((~zero).sum())} intra + "
        f"{int(zero.sum())} same-object edges, {topo.num_images} images, scene {topo.scene_seed}"
        f"{'' if scene else ' (no scene walls)'}",
        fontsize=8,
    )
    out = Path(path)
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out
