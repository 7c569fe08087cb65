"""Localisation to a map image: the GT-nearest image by pose (the paper's GT-PR), or the image
sharing the most instances with the frame (ties and no overlap -> nearest by pose)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from shared.geometry import wrap_angle
from shared.topomap import TopoMap


def pose_cost(image_poses: np.ndarray, pose: Sequence[float], heading_weight: float) -> np.ndarray:
    """Per map image: planar distance (m) + heading_weight (m/rad) * |yaw difference|."""
    d = np.hypot(image_poses[:, 0] - pose[0], image_poses[:, 1] - pose[1])
    dyaw = np.abs(wrap_angle(image_poses[:, 2] - pose[2]))
    return d + heading_weight * dyaw


def nearest_image(image_poses: np.ndarray, pose: Sequence[float], heading_weight: float) -> int:
    return int(np.argmin(pose_cost(image_poses, pose, heading_weight)))


def most_shared_image(
    topo: TopoMap, visible_ids: Sequence[int], pose: Sequence[float], heading_weight: float
) -> int:
    """Map image holding the most of `visible_ids`; among equals the nearest by pose."""
    hit = np.isin(topo.node_instance, np.asarray(visible_ids, np.int32))
    shared = np.bincount(topo.node_image[hit], minlength=topo.num_images)
    cost = pose_cost(topo.image_poses, pose, heading_weight)
    if shared.max() == 0:
        return int(np.argmin(cost))
    # Lexicographic: most shared first, then smallest pose cost.
    return int(np.lexsort((cost, -shared))[0])
