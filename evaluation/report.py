"""Benchmark report: per-episode JSONL rows (EpisodeResult.row()) -> tables.md laid out like
the paper's tables, the Opposite figure and the intent-noise figure. Metrics come from
evaluation.metrics; this module only groups rows and formats numbers."""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable, Iterable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from evaluation.experiments import (  # noqa: E402
    ABLATION_METHODS,
    MAIN_METHODS,
    MAIN_TASKS,
    NOISE_DEG,
    OPPOSITE_DEG,
)
from evaluation.metrics import Summary, summarize  # noqa: E402

log = logging.getLogger(__name__)

DASH = "–"
REQUIRED = ("experiment", "method", "task", "success", "steps", "shortest", "travelled")
REQUIRED += ("initial_distance", "final_distance")
TASK_TITLES = {"imitate": "Imitate", "alt_goal": "Alt Goal", "shortcut": "Shortcut"}
TASK_TITLES["reverse"] = "Reverse"
ABLATION_LABELS = {"base": "base (ObjectReact)", "intentreact": "both (IntentReact)"}

# Grouping keys that are not plain row fields. The opposite sign is drawn per episode, so the
# offset groups by magnitude; the noise alpha is not in EpisodeResult, the bench adds it.
DERIVED: dict[str, Callable[[dict], object]] = {
    "offset": lambda r: round(abs(float(r.get("heading_offset_deg", 0.0)))),
    "alpha": lambda r: None if r.get("noise_deg") is None else round(float(r["noise_deg"])),
}


def load_rows(jsonl_path: str | Path) -> list[dict]:
    """Rows of a results file; malformed lines are skipped with a warning naming the line,
    and a re-run of the same episode (resume) replaces the earlier row."""
    path = Path(jsonl_path)
    if not path.exists():
        raise FileNotFoundError(f"results file {path} does not exist; run `intentreact bench`")
    rows: dict[tuple, dict] = {}
    bad = 0
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            missing = [k for k in REQUIRED if k not in row] if isinstance(row, dict) else ["all"]
        except json.JSONDecodeError as exc:
            row, missing = None, [f"invalid JSON ({exc.msg})"]
        if missing:
            bad += 1
            log.warning("%s line %d skipped: missing %s", path, lineno, ", ".join(missing))
            continue
        key = tuple(row.get(k) for k in ("experiment", "method", "episode_id"))
        rows[key + (row.get("heading_offset_deg"), row.get("noise_deg"))] = row
    if bad:
        log.warning("%s: %d malformed line(s) skipped", path, bad)
    return list(rows.values())


def _value(row: dict, key: str) -> object:
    return DERIVED[key](row) if key in DERIVED else row.get(key)


def summarize_rows(
    rows: Iterable[dict], by: tuple[str, ...] = ("experiment", "method", "task")
) -> dict[tuple, Summary]:
    """Summary per group; keys are tuples of the `by` values (or DERIVED 'offset'/'alpha')."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(_value(r, k) for k in by), []).append(r)
    out: dict[tuple, Summary] = {}
    for key, g in groups.items():
        col = {k: [r[k] for r in g] for k in REQUIRED[3:]}
        try:
            out[key] = summarize(
                col["success"],
                col["shortest"],
                col["travelled"],
                final_dist=col["final_distance"],
                initial_dist=col["initial_distance"],
                steps=col["steps"],
            )
        except ValueError as exc:
            raise ValueError(f"rows of group {dict(zip(by, key, strict=True))}: {exc}") from exc
    return out


def _pct(x: float | None) -> str:
    return DASH if x is None or math.isnan(x) else f"{100 * x:.1f}"


def _num(x: float | None) -> str:
    return DASH if x is None or math.isnan(x) else f"{x:.1f}"


def _triple(s: Summary | None) -> str:
    return DASH if s is None else f"{_pct(s.sr)} / {_pct(s.spl)} / {_pct(s.sspl)}"


def sspl_drop(s: Summary | None, ref: Summary | None) -> float | None:
    """Paper §IV-C: Drop(theta) = (1 - SSPL(theta) / SSPL(0)) * 100."""
    if s is None or ref is None or ref.sspl <= 0:
        return None
    return (1.0 - s.sspl / ref.sspl) * 100.0


def _n_line(cells: Iterable[Summary | None]) -> str:
    ns = sorted({s.n for s in cells if s is not None})
    if not ns:
        return "N = 0 episodes (no results)."
    span = str(ns[0]) if len(ns) == 1 else f"{ns[0]}–{ns[-1]}"
    return f"N = {span} episodes per cell."


def _table(header: list[str], body: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(r) + " |" for r in body]


def _opposite(rows: list[dict]) -> dict[tuple, Summary]:
    return summarize_rows([r for r in rows if r["experiment"] == "opposite"], ("method", "offset"))


def _noise(rows: list[dict]) -> dict[tuple, Summary]:
    noise = [r for r in rows if r["experiment"] == "noise"]
    if any(r.get("noise_deg") is None for r in noise):
        log.warning("noise rows without 'noise_deg' are left out; the bench must record alpha")
    return summarize_rows([r for r in noise if r.get("noise_deg") is not None], ("alpha",))


def _delta(a: Summary | None, b: Summary | None) -> float | None:
    return None if a is None or b is None else 100.0 * (a.spl - b.spl)


def headline(rows: list[dict]) -> list[tuple[str, float | None, float]]:
    """(setting, IntentReact - ObjectReact SPL in points, required minimum) — the project's targets."""
    main = summarize_rows([r for r in rows if r["experiment"] == "main"], ("method", "task"))
    opp = _opposite(rows)
    need = {"shortcut": 10.0}  # targets: >= ObjectReact everywhere, +10 on Shortcut
    out = [
        (
            TASK_TITLES[t],
            _delta(main.get(("intentreact", t)), main.get(("objectreact", t))),
            need.get(t, 0.0),
        )
        for t in MAIN_TASKS
    ]
    o180 = _delta(opp.get(("intentreact", 180)), opp.get(("objectreact", 180)))
    return out + [("Opposite 180°", o180, 10.0)]


def write_tables(rows: list[dict], out_md: str | Path) -> Path:
    """tables.md: headline, main (Table I), Opposite, intent noise (Table II), ablation."""
    md = [
        "# IntentReact closed-loop benchmark",
        "",
        "## Headline: IntentReact − ObjectReact SPL",
        "",
    ]
    body = []
    for name, d, need in headline(rows):
        verdict = DASH if d is None else ("met" if d >= need else "NOT met")
        body.append([name, DASH if d is None else f"{d:+.1f}", f"≥ {need:+.0f}", verdict])
    md += _table(["setting", "Δ SPL (points)", "required", "verdict"], body)

    main = summarize_rows([r for r in rows if r["experiment"] == "main"], ("method", "task"))
    cells = {(m, t): main.get((m, t)) for m in MAIN_METHODS for t in MAIN_TASKS}
    md += ["", "## Main comparison (GT-Topological)", ""]
    md += ["Cells: SR / SPL / SSPL (%) · mean steps of successes. " + _n_line(cells.values()), ""]
    body = [
        [m]
        + [
            DASH if s is None else f"{_triple(s)} · {_num(s.mean_steps)}"
            for s in (cells[m, t] for t in MAIN_TASKS)
        ]
        for m in MAIN_METHODS
    ]
    md += _table(["Method"] + [TASK_TITLES[t] for t in MAIN_TASKS], body)

    opp = _opposite(rows)
    md += ["", "## Opposite: initial heading offset", ""]
    md += ["Cells: SPL / SSPL (%) / SSPL drop vs 0° (%) / mean steps. " + _n_line(opp.values()), ""]
    body = []
    for m in MAIN_METHODS:
        ref, row = opp.get((m, 0)), [m]
        for o in OPPOSITE_DEG:
            s, drop = opp.get((m, o)), sspl_drop(opp.get((m, o)), ref)
            row.append(
                DASH
                if s is None
                else f"{_pct(s.spl)} / {_pct(s.sspl)} / {_num(drop)} / {_num(s.mean_steps)}"
            )
        body.append(row)
    md += _table(["Method"] + [f"{o}°" for o in OPPOSITE_DEG], body)

    noise = _noise(rows)
    md += ["", "## Intent noise (IntentReact, constant bias ~ U[−α, α])", ""]
    md += ["Retention = SPL / SPL(0°). " + _n_line(noise.values()), ""]
    ref = noise.get((0,))
    body = []
    for a in NOISE_DEG:
        s = noise.get((a,))
        ret = None if s is None or ref is None or ref.spl <= 0 else s.spl / ref.spl
        body.append(
            [f"{a}°"]
            + (_triple(s).split(" / ") if s else [DASH] * 3)
            + [DASH if ret is None else f"{ret:.2f}"]
        )
    md += _table(["α", "SR (%)", "SPL", "SSPL", "Retention"], body)

    abl_rows = [r for r in rows if r["experiment"] == "ablation" and r["task"] == "imitate"]
    abl = summarize_rows(abl_rows, ("method",))
    md += ["", "## Ablation (Imitate)", ""]
    md += [
        "Contacts = mean simulator steps in contact with an obstacle per episode (the no-BEV "
        "variants slide along walls). " + _n_line(abl.values()),
        "",
    ]
    body = []
    for m in ABLATION_METHODS:
        s = abl.get((m,))
        contacts = [r.get("collisions", 0) for r in abl_rows if r["method"] == m]
        body.append(
            [ABLATION_LABELS.get(m, m), _num(s.mean_steps if s else None)]
            + (_triple(s).split(" / ") if s else [DASH] * 3)
            + [_num(sum(contacts) / len(contacts)) if contacts else DASH]
        )
    md += _table(["Method", "Steps", "SR (%)", "SPL", "SSPL", "Contacts"], body)

    out = Path(out_md)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(md) + "\n")
    return out


def _nan(x: float | None) -> float:
    return float("nan") if x is None else x


def plot_opposite(rows: list[dict], out_png: str | Path) -> Path:
    """The paper's Opposite figure: SPL, SSPL, SSPL drop %, mean steps vs offset per method."""
    opp = _opposite(rows)
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.8), dpi=110)
    panels = [("SPL (%)", lambda s, r: 100 * s.spl), ("SSPL (%)", lambda s, r: 100 * s.sspl)]
    panels += [
        ("SSPL drop (%)", lambda s, r: _nan(sspl_drop(s, r))),
        ("mean steps (successes)", lambda s, r: s.mean_steps),
    ]
    for ax, (title, metric) in zip(axes, panels, strict=True):
        for m in MAIN_METHODS:
            ref = opp.get((m, 0))
            ys = [metric(opp[m, o], ref) if (m, o) in opp else math.nan for o in OPPOSITE_DEG]
            ax.plot(OPPOSITE_DEG, ys, marker="o", lw=2 if m == "intentreact" else 1.3, label=m)
        ax.set(title=title, xlabel="initial heading offset (°)", xticks=OPPOSITE_DEG)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    n = sorted({s.n for s in opp.values()})
    fig.suptitle(
        f"Opposite task (N = {'/'.join(map(str, n)) or 0} episodes per point)", fontsize=11
    )
    return _save(fig, out_png)


def plot_noise(rows: list[dict], out_png: str | Path) -> Path:
    """IntentReact SR / SPL / SSPL vs the intent bias bound alpha."""
    noise = _noise(rows)
    fig, ax = plt.subplots(figsize=(5.5, 3.8), dpi=110)
    for name in ("sr", "spl", "sspl"):
        ys = [100 * getattr(noise[(a,)], name) if (a,) in noise else math.nan for a in NOISE_DEG]
        ax.plot(NOISE_DEG, ys, marker="o", label=name.upper())
    n = sorted({s.n for s in noise.values()})
    ax.set(
        title=f"Intent noise (N = {'/'.join(map(str, n)) or 0} per point)",
        xlabel="α (°)",
        ylabel="%",
        xticks=NOISE_DEG,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, out_png)


def _save(fig, out_png: str | Path) -> Path:
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
