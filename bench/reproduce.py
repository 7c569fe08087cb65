"""Re-run the benchmark's episodes for some scenes and compare every result row with a
committed results file, bit for bit except wall time (or float fields within --tolerance
metres, on a CPU other than the one that made the reference). Exit 1 on any difference.

    .venv/bin/python bench/reproduce.py [--seeds 100000-100003] [--reference results/bench/results.jsonl] [--tolerance 0]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from evaluation.bench import BenchOptions, run_bench  # noqa: E402
from evaluation.experiments import PAPER_EXPERIMENTS, jobs  # noqa: E402
from shared.conventions import parse_seeds  # noqa: E402

IGNORED = ("wall_s", "same_run_as")  # a shared run's row names the row it repeats
# the committed reference rows were made with the paper's refinement alone: before the safety
# layer's spin escape, its free-path fallback and its path toward the intent where the
# waypoint lies behind existed
COMMITTED = {"escape": False, "path_fallback": "off", "behind_waypoint": "rotate"}


def rows_by_key(path: Path, seeds: set[int]) -> dict[str, dict]:
    out = {}
    for line in path.read_text().splitlines():
        row = json.loads(line)
        if row.get("scene_seed") in seeds:
            out[row["key"]] = {k: v for k, v in row.items() if k not in IGNORED}
    return out


def _same(a: object, b: object, tolerance: float) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or abs(a - b) <= tolerance
    return a == b


def compare(
    reference: dict[str, dict], fresh: dict[str, dict], tolerance: float = 0.0
) -> list[str]:
    """One line per difference: a missing, extra or changed row (with the changed fields).
    `tolerance`: how far a float field (metres travelled, distances) may move; every other
    field (success, steps, contacts, ...) must be equal. 0: bit for bit."""
    problems = [f"missing in the fresh run: {k}" for k in sorted(set(reference) - set(fresh))]
    problems += [f"not in the reference: {k}" for k in sorted(set(fresh) - set(reference))]
    for k in sorted(set(reference) & set(fresh)):
        a, b = reference[k], fresh[k]
        fields = sorted(set(a) | set(b))
        diff = {f: (a.get(f), b.get(f)) for f in fields if not _same(a.get(f), b.get(f), tolerance)}
        if diff:
            problems.append(f"{k}: {diff}")
    return problems


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="100000-100003")
    ap.add_argument("--reference", type=Path, default=REPO / "results/bench/results.jsonl")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="keep the fresh run here")
    ap.add_argument(
        "--tolerance",
        type=float,
        default=0.0,
        help="metres a float field may move (0: bit for bit, for the machine that made the "
        "reference; another CPU's float kernels move the networks' trajectories in the last bits)",
    )
    a = ap.parse_args()
    seeds = parse_seeds(a.seeds)
    out = a.out or Path(tempfile.mkdtemp(prefix="ir-reproduce-"))
    t0 = time.time()
    results = run_bench(
        jobs(PAPER_EXPERIMENTS, seeds), BenchOptions(out_dir=out, workers=a.workers, **COMMITTED)
    )
    reference = rows_by_key(a.reference, set(seeds))
    problems = compare(reference, rows_by_key(results, set(seeds)), a.tolerance)
    print(
        f"reproduce: {len(reference)} reference rows for seeds {a.seeds}, "
        f"{len(problems)} differences, {time.time() - t0:.0f} s"
    )
    for p in problems[:50]:
        print("  " + p)
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
