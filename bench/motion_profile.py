"""Where the steps and metres of lock-step episodes go (`evaluation.motion_profile`), for
successes and failures apart: standing still, turning on the spot, forward commands the arc
check cut to 0, spin escapes and their repeats, metres per safety-layer reason against the
shortest path. Runs the episodes again with their trajectories (the stack's defaults, GT
perception); validation scenes by default.

    .venv/bin/python bench/motion_profile.py [--seeds 900-905] [--methods intentreact,tango] [--episodes 3]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from evaluation import bench  # noqa: E402
from evaluation.episode import CONTROL_DT  # noqa: E402
from evaluation.experiments import BESIDE_MAIN, jobs  # noqa: E402
from evaluation.motion_profile import MotionProfile, profile, summarize  # noqa: E402
from shared.conventions import parse_seeds  # noqa: E402


def _one(args: tuple) -> dict:
    job, opts = args
    row, res = bench.traced_job(job, opts, record=True)
    if res is None:
        return {"key": job.key, "error": row["error"]}
    steps = res.trajectory
    p = profile(
        [s.v for s in steps],
        [s.w for s in steps],
        [s.reason for s in steps],
        [s.pose[:2] for s in steps],
        CONTROL_DT,
    )
    return {"key": job.key, "method": job.method, "row": row, "profile": p.__dict__}


def groups(results: list[dict], order: tuple[str, ...] = ()) -> list[tuple]:
    """(method, success, episodes, `summarize` of them, their mean shortest path) per method
    and outcome that has episodes, methods in `order` first: what the table and the picture
    show."""
    out = []
    for method in _methods(results, order):
        for ok in (True, False):
            group = [r for r in results if r["method"] == method and r["row"]["success"] is ok]
            if group:
                s = summarize([MotionProfile(**r["profile"]) for r in group])
                shortest = sum(r["row"]["shortest"] for r in group) / len(group)
                out.append((method, ok, len(group), s, shortest))
    return out


def table(summaries: list[tuple]) -> list[str]:
    """One line per method and outcome of `groups`."""
    lines = [
        "| method | outcome | episodes | steps | still | turning | cut to 0 | turned (rad) "
        "| reversals | escapes (repeats) | metres commanded / shortest | metres by reason |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for method, ok, n, s, shortest in summaries:
        driven = sum(s["metres"].values())
        top = ", ".join(f"{k} {m:.2f}" for k, m in list(s["metres"].items())[:4])
        lines.append(
            f"| {method} | {'success' if ok else 'failure'} | {n} | "
            f"{s['steps']:.0f} | {100 * s['still']:.0f} % | {100 * s['turning']:.0f} % | "
            f"{100 * s['cut']:.1f} % | "
            f"{s['spun_rad']:.1f} | {s['reversals']:.1f} | {s['escapes']:.2f} "
            f"({s['repeats']:.2f}) | {driven:.2f} / {shortest:.2f} | {top} |"
        )
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="900-905")
    ap.add_argument("--methods", default="intentreact,expert+bev,tango+bev,tango")
    ap.add_argument(
        "--experiments",
        default=",".join(("main", *BESIDE_MAIN)),
        help="whose episodes (the main ones by default, with the methods run beside them)",
    )
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--scene-version", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("runs/motion_profile"), help="maps + rows")
    ap.add_argument(
        "--from",
        dest="saved",
        type=Path,
        help="tabulate (and plot) the profiles.jsonl of an earlier run instead of running",
    )
    args = ap.parse_args()
    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    if args.saved is not None:
        out = [json.loads(line) for line in args.saved.read_text().splitlines() if line.strip()]
        return report([r for r in out if "error" not in r], args.out, methods)
    exps = tuple(e.strip() for e in args.experiments.split(",") if e.strip())
    todo = jobs(exps, parse_seeds(args.seeds), methods, args.episodes)
    if not todo:
        print(f"no episodes: methods {methods} are in none of the experiments {exps}")
        return 1
    opts = bench.BenchOptions(out_dir=args.out, scene_version=args.scene_version)
    bench.check_runnable(todo, opts)
    args.out.mkdir(parents=True, exist_ok=True)
    work = [(j, opts) for j in todo]
    out = bench.map_traced(_one, work, args.workers, args.out / "profiles.jsonl", "episodes")
    ok = [r for r in out if "error" not in r]
    if len(ok) < len(out):
        print(f"{len(out) - len(ok)} episodes could not run (see {args.out / 'profiles.jsonl'})")
    return report(ok, args.out, methods)


def report(results: list[dict], out: Path, order: tuple[str, ...] = ()) -> int:
    """The table on stdout, the picture as `out`/motion_profile.png."""
    summaries = groups(results, order)
    print("\n".join(table(summaries)))
    out.mkdir(parents=True, exist_ok=True)
    path = plot(summaries, out / "motion_profile.png")
    print(f"wrote {path}")
    return 0


def plot(summaries: list[tuple], path: Path) -> Path:
    """One bar per method and outcome of `groups`: the shares of its steps driving, turning
    on the spot and standing still, with the metres commanded against the shortest path
    beside it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bars = [
        (f"{method}, {'successes' if ok else 'failures'} ({n})", s, sum(s["metres"].values()) / sh)
        for method, ok, n, s, sh in summaries
    ]
    fig, ax = plt.subplots(figsize=(8.5, 0.5 * len(bars) + 1.4))
    for i, (_, s, ratio) in enumerate(bars):
        drive = 1.0 - s["still"]
        turn, hold = s["turning"], s["still"] - s["turning"]
        ax.barh(i, drive, color="#4c9a2a", label="driving" if i == 0 else None)
        ax.barh(
            i, turn, left=drive, color="#e08a1e", label="turning on the spot" if i == 0 else None
        )
        ax.barh(i, hold, left=drive + turn, color="#9e9e9e", label="still" if i == 0 else None)
        ax.text(1.01, i, f"{s['steps']:.0f} steps, {ratio:.2f} x shortest", va="center", fontsize=8)
    ax.set_yticks(range(len(bars)), [b[0] for b in bars], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(0, 1)
    ax.set_xlabel("share of the episode's steps (mean steps and metres commanded / shortest path)")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _methods(results: list[dict], order: tuple[str, ...] = ()) -> list[str]:
    """The methods of `results`, those named in `order` first and in that order."""
    present = dict.fromkeys(r["method"] for r in results)
    return [m for m in order if m in present] + [m for m in present if m not in order]


if __name__ == "__main__":
    raise SystemExit(main())
