"""Two benchmark result files side by side (`intentreact compare A B`): a candidate against
what it would replace, paired over the episodes both ran, per task and over all of them.

Each row of the table is SR and SPL of A and of B, A - B with its 95 % bootstrap interval over
episode pairs (evaluation.stats.paired_difference), and how many episodes A gained (succeeded
where B failed) and lost.
"""

from __future__ import annotations

import json
from pathlib import Path

from evaluation.stats import contributions, episode_identity, paired_difference


def read_rows(path: Path, method: str | None = None) -> list[dict]:
    """A results.jsonl's episode rows (error rows and cut lines left out), of one method when
    given; raises ValueError naming the file when nothing is left."""
    if not path.is_file():
        raise ValueError(f"no such file: {path}")
    rows = []
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line cut by an interrupted write
        if isinstance(row, dict) and "success" in row and "error" not in row:
            if method is None or row.get("method") == method:
                rows.append(row)
    if not rows:
        which = f" of method {method!r}" if method else ""
        raise ValueError(f"{path}: no episode rows{which}")
    methods = {r.get("method") for r in rows}
    if len(methods) > 1:
        raise ValueError(f"{path}: rows of several methods {sorted(methods)}: name one (--method)")
    return rows


def compare(a_rows: list[dict], b_rows: list[dict], group: str = "task") -> list[dict]:
    """One entry per value of `group` over the common episodes, then 'all'."""
    a = {episode_identity(r): r for r in a_rows}
    b = {episode_identity(r): r for r in b_rows}
    common = [k for k in a if k in b]
    if not common:
        raise ValueError(f"no episode in common ({len(a)} in A, {len(b)} in B)")
    groups = sorted({str(a[k].get(group)) for k in common})
    out = []
    for name in [*groups, "all"]:
        keys = [k for k in common if name == "all" or str(a[k].get(group)) == name]
        ra, rb = [a[k] for k in keys], [b[k] for k in keys]
        ca, cb = contributions(ra), contributions(rb)
        entry = {"group": name, "n": len(keys)}
        for metric in ("sr", "spl"):
            d = paired_difference(ra, rb, metric)
            entry |= {
                f"{metric}_a": float(ca[metric].mean()),
                f"{metric}_b": float(cb[metric].mean()),
                f"d_{metric}": (d.mean, d.low, d.high),
            }
        entry["gained"] = int(((ca["sr"] > 0.5) & (cb["sr"] < 0.5)).sum())
        entry["lost"] = int(((ca["sr"] < 0.5) & (cb["sr"] > 0.5)).sum())
        out.append(entry)
    out[-1]["unpaired"] = len(a) + len(b) - 2 * len(common)
    return out


# the row fields that say how a run was made (absent: the regime's default)
SETTINGS = (
    "scene_version",
    "localize",
    "perception",
    "place",
    "association",
    "back_views",
    "track",
    "reproject",
    "gate",
    "base_error",
    "odometry",
    "realization",
    "path_fallback",
    "trapped",
    "behind_waypoint",
    "behind_waypoint_deg",
    "escape",
    "escape_toward",
    "escape_memory_s",
    "escape_wait",
    "weights",
    "env",
)


def settings_differences(a_rows: list[dict], b_rows: list[dict]) -> list[str]:
    """One line per setting the two files' rows were made with differently, so a reader sees
    what the comparison is of (an environment variable a screen was run with, say)."""

    def values(rows: list[dict], name: str) -> str:
        seen = sorted({json.dumps(r.get(name), sort_keys=True) for r in rows})
        return " | ".join("(absent)" if v in ("null", "{}") else v for v in seen)

    out = []
    for name in SETTINGS:
        va, vb = values(a_rows, name), values(b_rows, name)
        if va != vb:
            out.append(f"{name}: A {va}; B {vb}")
    return out


def table(entries: list[dict], group: str = "task") -> str:
    """Markdown, in points (%)."""

    def d(x: tuple) -> str:
        return f"{100 * x[0]:+.1f} [{100 * x[1]:+.1f}, {100 * x[2]:+.1f}]"

    lines = [
        f"| {group} | N | SR A / B | A - B SR | SPL A / B | A - B SPL | gained / lost |",
        "|---|---|---|---|---|---|---|",
    ]
    for e in entries:
        lines.append(
            f"| {e['group']} | {e['n']} | {100 * e['sr_a']:.1f} / {100 * e['sr_b']:.1f} | "
            f"{d(e['d_sr'])} | {100 * e['spl_a']:.1f} / {100 * e['spl_b']:.1f} | "
            f"{d(e['d_spl'])} | {e['gained']} / {e['lost']} |"
        )
    unpaired = entries[-1].get("unpaired", 0)
    if unpaired:
        lines.append(f"\n{unpaired} episodes ran in only one of the two files (left out).")
    return "\n".join(lines)
