"""Where the failed episodes of a results file stood: each is run again in lock-step with its
trajectory recorded (the stack's defaults, GT perception), and the spot it spent most of its
steps at is put down as near a door, near the goal or elsewhere (`evaluation.census`). Prints
one line per episode, whether the re-run reproduced the file's row, and the counts.

    .venv/bin/python bench/failure_census.py results/validation/shipped_amd_epyc.jsonl [--method intentreact] [--out runs/census]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from reproduce import IGNORED  # noqa: E402  (the fields a re-run may change)

from evaluation import bench  # noqa: E402
from evaluation.census import PLACES, census  # noqa: E402
from evaluation.experiments import Job  # noqa: E402


def failed_jobs(rows: list[dict], method: str, experiment: str) -> list[Job]:
    """The failed episodes of `method` in `experiment` (error rows are not episodes)."""
    out = []
    for r in rows:
        if r.get("method") != method or r.get("experiment") != experiment or "error" in r:
            continue
        if not r["success"]:
            out.append(Job.from_key(r["key"]))
    return out


def _one(args: tuple[Job, bench.BenchOptions, dict]) -> dict:
    job, opts, row = args
    fresh, res = bench.traced_job(job, opts, record=True)
    if res is None:
        return {"key": job.key, "error": fresh["error"]}
    scene = bench._W.scene_obj
    ep = bench._W.episode(job.scene_seed, job.task, job.index)
    steps = res.trajectory
    c = census(
        [s.pose[:2] for s in steps],
        [s.reason for s in steps],
        [d.center for d in scene.doors],
        ep.goal_xy,
    )
    same = all(fresh.get(k) == row.get(k) for k in set(fresh) | set(row) if k not in IGNORED)
    goal = scene.object_by_id(ep.goal_object)
    return {
        "key": job.key,
        "episode": fresh["episode_id"],
        "final_distance": fresh["final_distance"],
        "reproduced": same,
        "goal": goal.category,
        **{f: getattr(c, f) for f in ("spot", "dwell", "place", "door_m", "goal_m", "reasons")},
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("--method", default="intentreact")
    ap.add_argument("--experiment", default="main")
    ap.add_argument("--scene-version", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--out", type=Path, default=Path("runs/census"), help="maps cache + census.jsonl"
    )
    args = ap.parse_args()
    rows = [json.loads(line) for line in args.results.read_text().splitlines() if line.strip()]
    by_key = {r["key"]: r for r in rows}
    todo = failed_jobs(rows, args.method, args.experiment)
    if not todo:
        print(f"no failed {args.method} episodes of {args.experiment} in {args.results}")
        return 1
    opts = bench.BenchOptions(out_dir=args.out, scene_version=args.scene_version)
    args.out.mkdir(parents=True, exist_ok=True)
    work = [(j, opts, by_key[j.key]) for j in todo]
    out = bench.map_traced(_one, work, args.workers, args.out / "census.jsonl", "failed episodes")
    ok = [c for c in out if "error" not in c]
    for c in sorted(ok, key=lambda c: c["final_distance"]):
        r = c["reasons"]
        print(
            f"{c['episode']:18s} left {c['final_distance']:5.2f} m  dwell {c['dwell']:3d} at "
            f"({c['spot'][0]:5.1f}, {c['spot'][1]:5.1f})  {c['place']:5s} door {c['door_m']:.1f} m, "
            f"goal ({c['goal']}) {c['goal_m']:.1f} m  rotate {r.get('rotate', 0)} "
            f"turn_in_place {r.get('turn_in_place', 0)} escape {r.get('escape', 0)}"
            + ("" if c["reproduced"] else "  (re-run differs from the file's row)")
        )
    places = Counter(c["place"] for c in ok)
    print(
        f"{len(ok)} failed episodes: "
        + ", ".join(f"{p} {places.get(p, 0)}" for p in PLACES)
        + f"; {sum(c['final_distance'] < 1.1 for c in ok)} end < 1.1 m from the success region; "
        f"{sum(c['reproduced'] for c in ok)} of {len(ok)} re-runs reproduce their rows"
        + (f"; {len(out) - len(ok)} could not run" if len(out) > len(ok) else "")
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
