"""Estimated perception, frame by frame, as the perception service runs it: robot-height
frames (0.4 m) along each scene's first imitate route, offset from the teach poses as a robot
that does not retrace them (up to 0.5 m and 30 deg, seeded), against the estimated map of the
teach run (segmenter masks, RootSIFT association; version-2 textured scenes). Nothing from
the simulator reaches the pipeline except the true position for GT-PR; the truth scores it.

Prints per stage p50 / p90 ms (one thread), localisation recall@1 (within 2 m), matched
masks per frame and their precision (a match is right when the frame mask's and the map
node's majority GT ids agree; structure is not scored), frames with at least one match, and
the yaw: essential-matrix acceptance, error p50 / p90, fallback rate.

    .venv/bin/python bench/perception_frames.py [--seeds 900-905] [--place vlad|gt]
        [--associate-window 1] [--min-score 3] [--no-mutual] [--reversed]
        [--association features|depth|truth] [--reproject 0.1,2]

`--reversed` turns every frame round (a robot going back along the route, as on Reverse);
`--reproject SIGMA_M,SIGMA_DEG` also matches the masks no feature matched by projecting the
map's node points from the true pose perturbed by that noise (as the tracked pose would be;
`reprojected_nodes`), and scores those matches on their own;
`--association` builds the map with that mask association (truth: the teach images' true ids,
a bound).

Tune on validation scenes (< 100000); report on evaluation scenes.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from evaluation.estimated_map import back_view_options, build_estimated_map  # noqa: E402
from services.perception.config import PerceptionConfig  # noqa: E402
from services.perception.estimated.association import reprojected_nodes  # noqa: E402
from services.perception.estimated.mapfeatures import image_features  # noqa: E402
from services.perception.estimated.pipeline import (  # noqa: E402
    EstimatedPerception,
    FrameEstimate,
    match_scores,
)
from services.perception.estimated.segmentation import Segmenter  # noqa: E402
from services.perception.estimated.vlad import load_vocabulary  # noqa: E402
from services.sim.traversal import (  # noqa: E402
    first_imitate,
    frame_poses,
    offset_poses,
    render_traversal,
)
from shared.conventions import parse_seeds  # noqa: E402
from shared.geometry import wrap_angle  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="900-905")
    ap.add_argument("--place", choices=("vlad", "gt"), default="vlad")
    ap.add_argument("--associate-window", type=int, default=PerceptionConfig().associate_window)
    ap.add_argument("--min-score", type=int, default=PerceptionConfig().min_score)
    ap.add_argument("--no-mutual", action="store_true")
    ap.add_argument("--every", type=int, default=1, help="every n-th route pose")
    ap.add_argument("--reversed", action="store_true", help="frames facing back along the route")
    ap.add_argument(
        "--back-views",
        action="store_true",
        help="the teach run also looks back from every frame (a rear camera); the map "
        "associates each image with the next 6",
    )
    ap.add_argument("--association", choices=("features", "depth", "truth"), default="features")
    ap.add_argument(
        "--reproject",
        default=None,
        help="SIGMA_M,SIGMA_DEG: also match unmatched masks by projecting node points from the "
        "true pose with that noise",
    )
    a = ap.parse_args()
    noise = None
    if a.reproject is not None:
        try:
            sm, sd = (float(v) for v in a.reproject.split(","))
        except ValueError:
            ap.error(f"--reproject {a.reproject!r}: give SIGMA_M,SIGMA_DEG, e.g. 0.1,2")
        noise = (sm, math.radians(sd))
    rep_frame, rep_right, rep_wrong = [], 0, 0
    cv2.setNumThreads(1)
    cfg = PerceptionConfig()
    seg = Segmenter(cfg.segmenter)
    vocab = load_vocabulary(cfg.vocabulary) if a.place == "vlad" else None
    ms: dict[str, list[float]] = {}
    near, per_frame, any_match, right, wrong, yaw_err, yaw_from = [], [], [], 0, 0, [], []
    seeds = parse_seeds(a.seeds)
    for seed in seeds:
        with first_imitate(seed, 2) as (scene, sim, ep):
            structure = set(scene.structure_ids)
            trav = render_traversal(
                sim,
                ep.teach_route,
                look_at=ep.goal_xy,
                look_object=ep.goal_object,
                back_views=a.back_views,
            )
            rng = np.random.default_rng([seed, 11])
            poses = offset_poses(frame_poses(ep.teach_route)[:: a.every], rng)
            if a.reversed:
                poses = np.column_stack([poses[:, :2], wrap_angle(poses[:, 2] + math.pi)])
            frames = [(p, sim.render(pose=p, camera_height=0.4)) for p in poses]
        kw = {"structure_ids": tuple(structure)} if a.association == "truth" else {}
        if a.back_views:
            kw |= back_view_options()
        topo, _ = build_estimated_map(trav, seg, association=a.association, **kw)
        pipe = EstimatedPerception(
            topo,
            image_features(trav.rgb),
            seg,
            vocab,
            window=cfg.match_window,
            associate_window=a.associate_window,
            min_score=a.min_score,
            mutual=not a.no_mutual,
        )
        for pose, obs in frames:
            pipe.reset()  # independent frames: no yaw carried by odometry from the previous
            est = pipe(
                obs.rgb,
                obs.depth,
                0.4,
                obs.intrinsics,
                truth_pose=pose if a.place == "gt" else None,
            )
            for k, v in est.ms.items():
                ms.setdefault(k, []).append(v)
            ms.setdefault("total", []).append(sum(est.ms.values()))
            near.append(math.hypot(est.pose[0] - pose[0], est.pose[1] - pose[1]) <= 2.0)
            n, r, w = match_scores(est, obs.instances, topo, trav.instances, structure)
            right, wrong = right + r, wrong + w
            per_frame.append(n)
            any_match.append(n > 0)
            yaw_from.append(est.yaw_from)
            if noise is not None:
                r, w, k = _reprojected_scores(est, obs, pose, topo, trav, structure, noise, rng)
                rep_right, rep_wrong = rep_right + r, rep_wrong + w
                rep_frame.append(k)
            if est.yaw_from != "fallback":
                d = (est.pose[2] - pose[2] + math.pi) % (2 * math.pi) - math.pi
                yaw_err.append(abs(math.degrees(d)))
    print(
        f"scenes {seeds[0]}..{seeds[-1]} ({len(seeds)}), {len(near)} robot frames, place "
        f"{a.place}, associate window {a.associate_window}, min score {a.min_score}, "
        f"mutual {not a.no_mutual}, map association {a.association}"
        + (", frames reversed" if a.reversed else "")
        + (", teach run with back views" if a.back_views else "")
    )
    print("stage      |  p50 ms |  p90 ms")
    for k, v in ms.items():
        print(f"{k:10} | {np.percentile(v, 50):7.1f} | {np.percentile(v, 90):7.1f}")
    print(f"localised within 2 m: {np.mean(near):.3f}")
    print(
        f"matched masks per frame: mean {np.mean(per_frame):.2f}; frames with a match "
        f"{np.mean(any_match):.3f}; precision {right / max(right + wrong, 1):.3f} "
        f"({right} right, {wrong} wrong)"
    )
    if noise is not None:
        print(
            f"reprojected (pose noise {noise[0]:.2f} m, {math.degrees(noise[1]):.1f} deg): "
            f"{np.mean(rep_frame):.2f} more masks per frame; precision "
            f"{rep_right / max(rep_right + rep_wrong, 1):.3f} ({rep_right} right, {rep_wrong} "
            "wrong)"
        )
    e = np.array(yaw_err)
    fb = float(np.mean(np.array(yaw_from) == "fallback"))
    if e.size:
        print(
            f"yaw: essential accepted {1 - fb:.3f} (fallback {fb:.3f}); error p50 "
            f"{np.percentile(e, 50):.2f} deg, p90 {np.percentile(e, 90):.2f}, <= 5 deg "
            f"{np.mean(e <= 5):.3f}"
        )
    else:
        print(f"yaw: none accepted (fallback {fb:.3f})")


def _reprojected_scores(est, obs, pose, topo, trav, structure, noise, rng):
    """(right, wrong, masks) of the matches `reprojected_nodes` adds to `est`'s unmatched
    masks, projecting from `pose` perturbed by `noise` (sigma metres, sigma radians)."""
    sm, sr = noise
    noisy = (pose[0] + rng.normal(0, sm), pose[1] + rng.normal(0, sm), pose[2] + rng.normal(0, sr))
    found = reprojected_nodes(topo, est.labels, obs.depth, noisy, obs.intrinsics, 0.4)
    matched = [
        [] if nodes or label not in found else [found[label]]
        for label, nodes in zip(est.ids, est.matched, strict=True)
    ]
    only = FrameEstimate(est.labels, est.ids, matched, est.localized, est.pose, "", 0)
    n, r, w = match_scores(only, obs.instances, topo, trav.instances, structure)
    return r, w, n


if __name__ == "__main__":
    main()
