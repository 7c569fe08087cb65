"""RoboHop: steer toward the softmax-weighted pixel offset of the instances
with a valid topological distance, weights w_i = softmax(tau (1 - minmax(d_i))), tau = 5;
omega = -gain * x_off / (W / 2); fixed speed; turn in place when <= 1 valid instance."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.controller.baselines import ray_waypoints
from shared.messages import Guidance


@dataclass(frozen=True)
class RoboHopParams:
    tau: float = 5.0
    gain: float = 1.0


def centroids_u(instances: np.ndarray, ids: list[int]) -> np.ndarray:
    """Mean column (pixels) of each instance's mask; NaN where the mask is empty."""
    cols = np.broadcast_to(np.arange(instances.shape[1]), instances.shape)
    out = np.full(len(ids), np.nan)
    for k, i in enumerate(ids):  # a handful of instances per frame
        m = instances == i
        if m.any():
            out[k] = cols[m].mean()
    return out


def robohop_steer(g: Guidance, p: RoboHopParams = RoboHopParams()) -> tuple[float, bool]:
    """(omega, turn_in_place). Turning in place goes toward the lone valid instance, else left."""
    d = np.asarray(g.distances, np.float64)
    u = centroids_u(g.instances, g.instance_ids)
    valid = (d < g.outlier) & np.isfinite(d) & np.isfinite(u)
    half_w = g.instances.shape[1] / 2
    if valid.sum() <= 1:
        side = -np.sign(u[valid][0] - half_w) if valid.any() else 1.0
        return float(side or 1.0) * p.gain, True
    dv, uv = d[valid], u[valid]
    span = dv.max() - dv.min()
    norm = (dv - dv.min()) / span if span > 0 else np.zeros_like(dv)
    logits = p.tau * (1.0 - norm)
    w = np.exp(logits - logits.max())
    w /= w.sum()
    x_off = float(np.sum(w * (uv - half_w)))
    return -p.gain * x_off / half_w, False


def robohop_waypoints(g: Guidance, p: RoboHopParams = RoboHopParams()) -> np.ndarray:
    omega, spin = robohop_steer(g, p)
    return ray_waypoints(omega, turn_in_place=spin)
