"""How far estimated perception's pose is from the truth along closed-loop episodes
(IntentReact on estimated maps, lock-step), with VLAD-PR's position tracked by odometry
between PnP fixes (`--track odometry`, the default) and without (`off`: the localised map
image's): per setting, the position error p50 / p90 and the share of frames more than 2 m
off, the yaw error p50 / p90, and the episodes' SR. Each setting drives its own episodes
(the estimated pose steers the robot), so the frames differ as the trajectories do.

    .venv/bin/python bench/localisation_error.py [--seeds 900-902] [--tasks imitate,shortcut]
        [--place vlad|gt] [--base-error 0.05] [--settings odometry,calibrated,off]
        [--gate on|off|both] [--odometry none,0.02] [--out runs/localisation_error]

`--base-error`: the simulated base strays from its commands by that relative sigma
(services/sim/base_error.py), so the odometry the position is carried by drifts;
`calibrated` corrects the commanded turns by what the yaw fixes measured of the base.
`--gate`: tracked settings with the fix gate (a fix that jumps waits for others to confirm
it; the default), without it, or both side by side. `--odometry`: the base publishing its
odometry with that relative error (services/sim/odometry.py), which the pose is then carried
by instead of the commands; "none" (the default) publishes none; a list runs each.

Tune on validation scenes (< 100000); report on evaluation scenes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from evaluation import bench  # noqa: E402
from evaluation.experiments import Job  # noqa: E402
from services.perception.config import TRACKS  # noqa: E402
from services.sim.episodes import TASKS  # noqa: E402
from shared.conventions import parse_seeds  # noqa: E402
from shared.geometry import wrap_angle  # noqa: E402

SETTINGS = ("odometry", "off")  # run by default; --settings may name any of TRACKS


def pose_errors(truth: list, estimated: list) -> dict[str, list[float]]:
    """Per frame with an estimate: planar distance (m) and |yaw difference| (deg) between the
    estimated and the true pose; frames without an estimate (None) are left out."""
    pairs = [(t, e) for t, e in zip(truth, estimated, strict=True) if e is not None]
    if not pairs:
        return {"position_m": [], "yaw_deg": []}
    t = np.array([p[0] for p in pairs], np.float64)
    e = np.array([p[1] for p in pairs], np.float64)
    d = np.hypot(e[:, 0] - t[:, 0], e[:, 1] - t[:, 1])
    dyaw = np.degrees(np.abs(wrap_angle(e[:, 2] - t[:, 2])))
    return {"position_m": d.tolist(), "yaw_deg": dyaw.tolist()}


def summary(
    results: list[dict], setting: str, gate: bool = True, odometry: float | None = None
) -> str:
    """One table line: the frames and episodes of `setting` (with the fix gate or without;
    untracked settings have none), on a base publishing its odometry with that error or not."""
    gate = gate and setting != "off"
    rows = [
        r
        for r in results
        if r.get("track") == setting
        and r.get("gate", False) == gate
        and r.get("odometry") == odometry
        and "error" not in r
    ]
    name = f"{setting}{', gate' if gate else ''}"
    name += "" if odometry is None else f", base odometry {odometry:g}"
    pos = np.concatenate([r["position_m"] for r in rows] or [np.zeros(0)])
    yaw = np.concatenate([r["yaw_deg"] for r in rows] or [np.zeros(0)])
    if pos.size == 0:
        return f"| {name} | 0 | – | – | – | – | – | – |"
    sr = 100.0 * np.mean([r["success"] for r in rows])
    return (
        f"| {name} | {len(rows)} | {pos.size} | {np.median(pos):.2f} / "
        f"{np.percentile(pos, 90):.2f} | {100 * np.mean(pos > 0.5):.1f} % | "
        f"{100 * np.mean(pos > 2.0):.1f} % | {np.median(yaw):.1f} / "
        f"{np.percentile(yaw, 90):.1f} | {sr:.1f} |"
    )


def _one(args: tuple) -> dict:
    job, opts = args
    row, res = bench.traced_job(job, opts, record=True)
    setting = {"track": opts.track, "gate": opts.gating, "odometry": opts.odometry}
    if res is None:
        return {"key": job.key, **setting, "error": row["error"]}
    steps = res.trajectory
    errors = pose_errors([s.pose for s in steps], [s.estimated_pose for s in steps])
    return {"key": job.key, **setting, "success": row["success"], **errors}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="900-902")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--place", choices=("vlad", "gt"), default="vlad")
    ap.add_argument("--settings", default=",".join(SETTINGS), help="track settings to run")
    ap.add_argument("--gate", choices=("on", "off", "both"), default="on")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--base-error", type=float, default=0.0, help="the base's relative error (0: exact)"
    )
    ap.add_argument(
        "--odometry",
        default="none",
        help="the base's odometry error(s), comma-separated; none: it publishes none",
    )
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "localisation_error")
    a = ap.parse_args()
    try:
        odometries = [
            None if o.strip() == "none" else float(o) for o in a.odometry.split(",") if o.strip()
        ]
    except ValueError:
        ap.error(f"--odometry {a.odometry!r}: comma-separated relative errors or none")
    tasks = [t.strip() for t in a.tasks.split(",") if t.strip()]
    settings = [s.strip() for s in a.settings.split(",") if s.strip()]
    for t in tasks:
        if t not in TASKS:
            ap.error(f"--tasks: {t!r} is not a task; choose from {', '.join(TASKS)}")
    for s in settings:
        if s not in TRACKS:
            ap.error(f"--settings: {s!r}; choose from {', '.join(TRACKS)}")
    gates = {"on": [True], "off": [False], "both": [False, True]}[a.gate]
    runs = [
        (s, g, o) for o in odometries for s in settings for g in (gates if s != "off" else [False])
    ]
    a.out.mkdir(parents=True, exist_ok=True)
    work = []
    for setting, gate, odometry in runs:
        try:  # the benchmark's own checks name a bad base error or odometry
            opts = bench.BenchOptions(
                out_dir=a.out,
                scene_version=2,
                perception="estimated",
                place=a.place,
                track=setting,
                gate=gate,
                workers=1,
                base_error=a.base_error,
                odometry=odometry,
            )
        except ValueError as e:
            ap.error(str(e))
        for seed in parse_seeds(a.seeds):
            work += [(Job("main", "intentreact", seed, t), opts) for t in tasks]
    results = bench.map_traced(_one, work, a.workers, a.out / "errors.jsonl", "episodes")
    print(
        f"IntentReact, estimated perception ({a.place.upper()}-PR), {a.seeds} x {a.tasks}, "
        f"base error {a.base_error}"
    )
    print(
        "| track | episodes | frames | position error p50 / p90 m | over 0.5 m | over 2 m "
        "| yaw error p50 / p90 deg | SR % |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for setting, gate, odometry in runs:
        print(summary(results, setting, gate, odometry))
    print(f"frames: {a.out / 'errors.jsonl'}")


if __name__ == "__main__":
    main()
