"""Benchmark report: per-episode JSONL rows (EpisodeResult.row()) -> tables.md laid out like
the paper's tables, the Opposite figure, the intent-noise figure and the paired-difference
figure. Metrics come from evaluation.metrics and their intervals from evaluation.stats; this
module only groups rows and formats numbers."""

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
    BOUND_METHODS,
    CONTACT_METHODS,
    MAIN_METHODS,
    MAIN_TASKS,
    NOISE_DEG,
    OPPOSITE_DEG,
)
from evaluation.metrics import Summary, summarize  # noqa: E402
from evaluation.stats import PairedDifference, estimate, paired_difference  # noqa: E402

log = logging.getLogger(__name__)

DASH = "–"
REQUIRED = ("experiment", "method", "task", "success", "steps", "shortest", "travelled")
REQUIRED += ("initial_distance", "final_distance")
TASK_TITLES = {"imitate": "Imitate", "alt_goal": "Alt Goal", "shortcut": "Shortcut"}
TASK_TITLES["reverse"] = "Reverse"
ABLATION_LABELS = {"base": "base (ObjectReact)", "intentreact": "both (IntentReact)"}
OURS = "intentreact"
BASELINES = tuple(m for m in MAIN_METHODS if m != OURS)
CI_NOTE = (
    "95% percentile bootstrap over episodes (2000 resamples, seed 0); [x, x] means the "
    "episodes did not vary, not that the value is certain."
)

# estimated perception's settings in table order: (localiser, teach runs with back views,
# VLAD-PR's position between PnP fixes, map nodes reprojected, jumping fixes gated; rows
# made without tracking lack "track", without reprojection "reproject", without the gate "gate")
PERCEPTION_SETTINGS = tuple(
    setting
    for back in (False, True)
    for setting in (
        ("gt", back, "off", False, False),
        ("vlad", back, "off", False, False),
        *(
            ("vlad", back, track, reproject, gate)
            for gate in (False, True)
            for reproject in (False, True)
            for track in ("odometry", "calibrated")
        ),
    )
)
GT_PR = PERCEPTION_SETTINGS[0]
PAIRED = ("sr", "spl")


Setting = tuple[str, bool, str, bool, bool]


def _setting(row: dict) -> Setting:
    return (
        row.get("place", "gt"),
        bool(row.get("back_views", False)),
        row.get("track", "off"),
        bool(row.get("reproject", False)),
        bool(row.get("gate", False)),
    )


def _setting_label(setting: Setting) -> str:
    place, back, track, reproject, gate = setting
    label = {"gt": "GT-PR", "vlad": "VLAD-PR"}[place]
    if track == "odometry":
        label += ", odometry between PnP fixes"
    elif track == "calibrated":
        label += ", calibrated odometry between PnP fixes"
    if reproject:
        label += ", map nodes reprojected"
    if gate:
        label += ", jumping fixes confirmed"
    return label + (", back views" if back else "")


# Grouping keys that are not plain row fields. The opposite sign is drawn per episode, so the
# offset groups by magnitude; the noise alpha is not in EpisodeResult, the bench adds it.
DERIVED: dict[str, Callable[[dict], object]] = {
    "offset": lambda r: round(abs(float(r.get("heading_offset_deg", 0.0)))),
    "alpha": lambda r: None if r.get("noise_deg") is None else round(float(r["noise_deg"])),
    "setting": _setting,  # estimated perception's localiser and teach views
}


def load_rows(jsonl_path: str | Path) -> list[dict]:
    """Rows of a results file; malformed lines are skipped with a warning naming the line,
    and a re-run of the same episode in the same perception setting (resume) replaces the
    earlier row."""
    path = Path(jsonl_path)
    if not path.exists():
        raise FileNotFoundError(f"results file {path} does not exist; run `intentreact bench`")
    rows: list[dict] = []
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
        rows.append(row)
    if bad:
        log.warning("%s: %d malformed line(s) skipped", path, bad)
    return merge_rows(rows)


def _row_key(row: dict) -> tuple:
    """What one episode of one method is: the perception setting is part of it (one file may
    hold the GT-PR and the VLAD-PR runs of the same episodes, on maps with and without back
    views, tracked or not), and so is a base that strays from its commands or measures them,
    and the realisation that drew the episode's trajectory."""
    key = tuple(row.get(k) for k in ("experiment", "method", "episode_id"))
    base = (row.get("base_error", 0.0), row.get("odometry"), row.get("realization", 0))
    setting = (row.get("perception", "gt"), *_setting(row), *base)
    return key + (row.get("heading_offset_deg"), row.get("noise_deg")) + setting


def merge_rows(rows: Iterable[dict]) -> list[dict]:
    """Rows of several results files as one: a later row of the same episode replaces an
    earlier one, as a resumed run's does in one file."""
    return list({_row_key(r): r for r in rows}.values())


def write_report(
    rows: list[dict], out_dir: str | Path, experiments: Iterable[str] | None = None
) -> list[Path]:
    """tables.md and each plot the rows allow (Opposite, intent noise, paired differences);
    `experiments`: plot only for these (default: every experiment the rows hold)."""
    out = Path(out_dir)
    written = [write_tables(rows, out / "tables.md")]
    present = {r["experiment"] for r in rows} if experiments is None else set(experiments)
    if "opposite" in present:
        written.append(plot_opposite(rows, out / "opposite.png"))
    if "noise" in present:
        written.append(plot_noise(rows, out / "noise.png"))
    if present & {"main", "opposite"}:
        written.append(plot_paired(rows, out / "paired.png"))
    return written


def _value(row: dict, key: str) -> object:
    return DERIVED[key](row) if key in DERIVED else row.get(key)


def group_rows(rows: Iterable[dict], by: tuple[str, ...]) -> dict[tuple, list[dict]]:
    """Rows per group; keys are tuples of the `by` values (or DERIVED 'offset'/'alpha')."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(_value(r, k) for k in by), []).append(r)
    return groups


def summarize_rows(
    rows: Iterable[dict], by: tuple[str, ...] = ("experiment", "method", "task")
) -> dict[tuple, Summary]:
    """Summary per group; keys are tuples of the `by` values (or DERIVED 'offset'/'alpha')."""
    out: dict[tuple, Summary] = {}
    for key, g in group_rows(rows, by).items():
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


def _ci(rows: list[dict] | None, metrics: tuple[str, ...]) -> str:
    """'58.3 [41.7, 75.0] / 51.4 [36.9, 65.9]': each metric in % with its 95% interval."""
    cells = [estimate(rows, m) for m in metrics] if rows else []
    return (
        " / ".join(
            f"{_pct(e.mean)} [{_pct(e.low)}, {_pct(e.high)}]" for e in cells if e is not None
        )
        or DASH
    )


def _ci_table(
    rows: list[dict],
    by: str,
    columns: tuple[object, ...],
    header: list[str],
    metrics: tuple[str, ...],
) -> list[str]:
    """Intervals of `metrics` per method (rows) and `by` value (columns), under a main table."""
    groups = group_rows(rows, ("method", by))
    names = " / ".join(m.upper() for m in metrics)
    md = ["", f"Intervals: {names} (%) [95%]. " + CI_NOTE, ""]
    body = [[m] + [_ci(groups.get((m, c)), metrics) for c in columns] for m in MAIN_METHODS]
    return md + _table(header, body)


# (experiment, task or offset magnitude, baseline) -> the paired difference, or the reason
# there is none (episode sets differ); absent where a method has no rows there
Paired = dict[tuple[str, object, str], PairedDifference | str]


def _compared(rows: list[dict]) -> dict[tuple[str, str, object], list[dict]]:
    """Rows of the compared experiments per (experiment, method, task | offset magnitude)."""
    out = group_rows(
        [r for r in rows if r["experiment"] == "main"], ("experiment", "method", "task")
    )
    opp = [r for r in rows if r["experiment"] == "opposite"]
    return out | group_rows(opp, ("experiment", "method", "offset"))


def paired_differences(rows: list[dict], metric: str, intersect: bool = False) -> Paired:
    """IntentReact − each baseline in `metric` per main task and per Opposite offset, over
    the episodes both ran (evaluation.stats.paired_difference)."""
    cells = _compared(rows)
    out: Paired = {}
    for (exp, method, group), ours in cells.items():
        if method != OURS:
            continue
        for b in BASELINES:
            if (exp, b, group) not in cells:
                continue
            try:
                out[exp, group, b] = paired_difference(
                    ours, cells[exp, b, group], metric, intersect=intersect
                )
            except ValueError as exc:
                out[exp, group, b] = str(exc)
    return out


def _diff(d: PairedDifference | str | None, mean: bool = True) -> str:
    """'+11.7 [-5.6, +28.9]' in points, ' *' when the interval excludes 0; '– †' where the
    comparison was refused (its reason is a † note)."""
    if not isinstance(d, PairedDifference):
        return DASH if d is None else f"{DASH} †"
    ci = f"[{100 * d.low:+.1f}, {100 * d.high:+.1f}]"
    if not mean:
        return ci
    return f"{100 * d.mean:+.1f} {ci}" + (" *" if d.excludes_zero else "")


def _paired_section(
    exp: str, groups: list[tuple[object, str]], sr: Paired, spl: Paired
) -> list[str]:
    """Table IntentReact − baseline per group with N, then a † note per refused comparison."""
    body, notes = [], []
    for g, title in groups:
        for b in BASELINES:
            d_sr, d_spl = sr.get((exp, g, b)), spl.get((exp, g, b))
            if isinstance(d_spl, str):
                notes.append(f"† {title}, {OURS} vs {b}: {d_spl}")
            n = DASH
            if isinstance(d_spl, PairedDifference):
                n = str(d_spl.n) + (f" ({d_spl.unpaired} unpaired)" if d_spl.unpaired else "")
            body.append([title, b, n, _diff(d_sr), _diff(d_spl)])
    md = [
        f"Paired difference {OURS} − baseline over the same episodes, in points; "
        "* = the 95% interval excludes 0.",
        "",
    ]
    md += _table(["", "baseline", "N", "Δ SR [95%]", "Δ SPL [95%]"], body)
    return md + ([""] + notes if notes else [])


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


def contact_rates(rows: list[dict]) -> dict[tuple[str, str], tuple[float, float, int]]:
    """(method, task) -> (% of episodes with any step in contact, mean contact steps, N)."""
    out = {}
    for (m, t), group in group_rows(rows, ("method", "task")).items():
        hits = [int(r.get("collisions", 0)) for r in group if "success" in r]
        if hits:
            share = 100.0 * sum(h > 0 for h in hits) / len(hits)
            out[m, t] = (share, sum(hits) / len(hits), len(hits))
    return out


def _contact_table(main_rows: list[dict], header: list[str]) -> list[str]:
    """Contacts beside success: the simulator lets a base slide along what it touches and
    success does not look at it, so a method that touches the walls is not told apart by
    SR or SPL alone."""
    rates = contact_rates(main_rows)
    body = [
        [m]
        + [
            DASH if (m, t) not in rates else f"{rates[m, t][0]:.0f} % · {rates[m, t][1]:.1f}"
            for t in MAIN_TASKS
        ]
        for m in MAIN_METHODS
    ]
    return [
        "",
        "Contact: episodes with any step in contact with an obstacle (%) · mean contact steps "
        "per episode. The simulator lets the base slide along what it touches and success "
        "ignores it.",
        "",
    ] + _table(header, body)


def write_tables(rows: list[dict], out_md: str | Path, intersect: bool = False) -> Path:
    """tables.md: headline, main (Table I), Opposite, intent noise (Table II), ablation; the
    main and Opposite tables with intervals and paired differences. A comparison whose two
    episode sets differ is left out and named (†) unless `intersect`: then it pairs the
    common episodes and says how many were unpaired."""
    everything = rows
    estimated = any(r.get("perception") == "estimated" for r in rows)
    if estimated:  # the comparisons pair one setting's episodes: GT-PR forward-only first
        rows = next(
            chosen
            for setting in PERCEPTION_SETTINGS
            if (chosen := [r for r in rows if _setting(r) == setting])
        )
    sr, spl = paired_differences(rows, "sr", intersect), paired_differences(rows, "spl", intersect)
    md = [
        "# IntentReact closed-loop benchmark",
        "",
        "## Headline: IntentReact − ObjectReact SPL",
        "",
    ]
    body = []
    paired = [spl.get(("main", t, "objectreact")) for t in MAIN_TASKS]
    paired.append(spl.get(("opposite", 180, "objectreact")))
    for (name, d, need), p in zip(headline(rows), paired, strict=True):
        verdict = DASH if d is None else ("met" if d >= need else "NOT met")
        shown = DASH if d is None else f"{d:+.1f}"
        body.append([name, shown, _diff(p, mean=False), f"≥ {need:+.0f}", verdict])
    md += _table(["setting", "Δ SPL (points)", "paired 95%", "required", "verdict"], body)
    md += ["", "The verdict compares the point estimate; the interval says how sure it is."]

    main = summarize_rows([r for r in rows if r["experiment"] == "main"], ("method", "task"))
    cells = {(m, t): main.get((m, t)) for m in MAIN_METHODS for t in MAIN_TASKS}
    md += [
        "",
        "## Main comparison "
        + (
            f"(estimated perception, {_setting_label(_setting(rows[0]))})"
            if estimated
            else "(GT-Topological)"
        ),
        "",
    ]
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
    main_rows = [r for r in rows if r["experiment"] == "main"]
    header = ["Method"] + [TASK_TITLES[t] for t in MAIN_TASKS]
    md += _contact_table(main_rows, header)
    md += _ci_table(main_rows, "task", MAIN_TASKS, header, ("sr", "spl"))
    md += [""] + _paired_section("main", [(t, TASK_TITLES[t]) for t in MAIN_TASKS], sr, spl)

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
    opp_rows = [r for r in rows if r["experiment"] == "opposite"]
    header = ["Method"] + [f"{o}°" for o in OPPOSITE_DEG]
    md += _ci_table(opp_rows, "offset", OPPOSITE_DEG, header, ("spl", "sspl"))
    md += [""] + _paired_section("opposite", [(o, f"{o}°") for o in OPPOSITE_DEG], sr, spl)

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
    md += _beside_main_section(rows, "contact")
    md += _beside_main_section(rows, "bound")
    if estimated:
        md += ["", "## Learned perception (the paper's second table)", ""]
        md += learned_perception_table(everything)

    out = Path(out_md)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(md) + "\n")
    return out


BESIDE_MAIN_TEXT = {
    "contact": (
        "Contact-free TANGO",
        ("tango", *CONTACT_METHODS),
        "TANGO's waypoints through the safety layer that keeps IntentReact off the walls "
        "(BEV refinement and spin escape; the escape heads for the most open direction, TANGO "
        "carries no intent), on the main experiment's episodes.",
    ),
    "bound": (
        "The geodesic expert as a bound",
        BOUND_METHODS,
        "Not a method: the waypoints the networks are trained to imitate (the geodesic "
        "expert's, from the simulator's distance field at the true pose), executed as they are "
        "(`expert`) and through IntentReact's safety layer with the planner's intent for the "
        "escape (`expert+bev`), on the main experiment's episodes. What a perfect waypoint "
        "network would score with each way of driving.",
    ),
}


def _beside_main_section(rows: list[dict], experiment: str) -> list[str]:
    """An experiment run on the main experiment's episodes (contact, bound): its methods
    beside TANGO and IntentReact per task, and IntentReact − each over the same episodes
    (nothing without its rows)."""
    title, compared, text = BESIDE_MAIN_TEXT[experiment]
    # its rows are the main experiment's episodes: pair them under that name
    extra = [r | {"experiment": "main"} for r in rows if r["experiment"] == experiment]
    if not extra:
        return []
    main = [r for r in rows if r["experiment"] == "main"]
    order = dict.fromkeys(("tango", *compared, OURS))
    shown = [m for m in order if any(r["method"] == m for r in main + extra)]
    cells = summarize_rows(main + extra, ("method", "task"))
    rates = contact_rates(main + extra)
    header = ["Method"] + [TASK_TITLES[t] for t in MAIN_TASKS]
    body = []
    for m in shown:
        row = [m]
        for t in MAIN_TASKS:
            c, rate = cells.get((m, t)), rates.get((m, t))
            row.append(
                DASH
                if c is None or rate is None
                else f"{_triple(c)} · {_num(c.mean_steps)} · {rate[0]:.0f} %"
            )
        body.append(row)
    md = [
        "",
        f"## {title} (experiment `{experiment}`)",
        "",
        text + " Cells: SR / SPL / SSPL (%) · mean steps of successes · episodes with any "
        "contact. " + _n_line(cells.values()),
        "",
    ]
    md += _table(header, body)
    groups = group_rows(main + extra, ("method", "task"))
    diffs = []
    for b in compared:
        for t in MAIN_TASKS:
            ours, theirs = groups.get((OURS, t)), groups.get((b, t))
            if not ours or not theirs:
                continue
            try:
                d = [paired_difference(ours, theirs, m, intersect=True) for m in ("sr", "spl")]
            except ValueError as exc:
                diffs.append([TASK_TITLES[t], b, DASH, f"{DASH} ({exc})", DASH])
                continue
            n = str(d[1].n) + (f" ({d[1].unpaired} unpaired)" if d[1].unpaired else "")
            diffs.append([TASK_TITLES[t], b, n, _diff(d[0]), _diff(d[1])])
    if diffs:
        md += [
            "",
            f"Paired {OURS} − each over the common episodes, in points; * = the 95% "
            "interval excludes 0.",
            "",
        ]
        md += _table(["", "against", "N", "Δ SR [95%]", "Δ SPL [95%]"], diffs)
    return md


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


def plot_paired(rows: list[dict], out_png: str | Path, intersect: bool = False) -> Path:
    """Paired SPL difference IntentReact − baseline with its 95% interval: per main task and
    per Opposite offset, one bar per baseline; comparisons with differing episodes are absent."""
    spl = paired_differences(rows, "spl", intersect)
    panels = [("main", [(t, TASK_TITLES[t]) for t in MAIN_TASKS], "Main")]
    panels.append(("opposite", [(o, f"{o}°") for o in OPPOSITE_DEG], "Opposite"))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), dpi=110)
    for ax, (exp, groups, title) in zip(axes, panels, strict=True):
        for j, b in enumerate(BASELINES):
            ys, xs, err = [], [], [[], []]
            for i, (g, _) in enumerate(groups):
                d = spl.get((exp, g, b))
                if isinstance(d, PairedDifference):
                    ys.append(i + (j - 1) * 0.22)
                    xs.append(100 * d.mean)
                    # a percentile interval need not contain the mean; errorbar wants >= 0
                    err[0].append(max(0.0, 100 * (d.mean - d.low)))
                    err[1].append(max(0.0, 100 * (d.high - d.mean)))
            ax.errorbar(xs, ys, xerr=err, fmt="o", capsize=3, label=f"− {b}")
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_yticks(range(len(groups)), [name for _, name in groups])
        ax.invert_yaxis()
        ax.set(title=f"{title}: {OURS} − baseline", xlabel="Δ SPL (points), 95% interval")
        ax.grid(alpha=0.3, axis="x")
    axes[0].legend(fontsize=8)
    ns = sorted({d.n for d in spl.values() if isinstance(d, PairedDifference)})
    fig.suptitle(f"Paired SPL difference (N = {'/'.join(map(str, ns)) or 0} episode pairs)")
    return _save(fig, out_png)


def _save(fig, out_png: str | Path) -> Path:
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


def learned_perception_table(rows: list[dict]) -> list[str]:
    """The paper's learned-perception table from main-experiment rows of estimated
    perception: one line per (method, localiser), GT-PR lines first, SR / SPL / SSPL (%)."""
    est = [r for r in rows if r.get("perception") == "estimated" and r["experiment"] == "main"]
    cells = summarize_rows(est, ("method", "setting", "task"))
    body = []
    for setting in PERCEPTION_SETTINGS:
        for m in MAIN_METHODS:
            line = [cells.get((m, setting, t)) for t in MAIN_TASKS]
            if any(s is not None for s in line):
                body.append([f"{m} ({_setting_label(setting)})"] + [_triple(s) for s in line])
    out = ["Cells: SR / SPL / SSPL (%). " + _n_line(s for s in cells.values()), ""]
    out += _table(["Method (localiser)", *(TASK_TITLES[t] for t in MAIN_TASKS)], body)
    return out + ["", *_learned_paired(est)]


def _learned_paired(est: list[dict]) -> list[str]:
    """IntentReact in each perception setting minus each method with GT-PR on maps of the
    same teach views (its own GT-PR row included), per task and over all, paired over the
    episodes both ran."""
    groups = group_rows(est, ("method", "setting", "task"))
    body = []
    for setting in PERCEPTION_SETTINGS:
        ref = ("gt", setting[1], "off", False, False)  # GT-PR on the same maps
        for b in MAIN_METHODS:
            if (setting, b) == (ref, OURS):
                continue
            if line := _learned_line(groups, setting, b, ref):
                body.append(line)
    if not body:
        return []
    md = [
        "Paired difference SR / SPL in points over the episodes both ran (N; episodes of only "
        "one left out and counted); * = the 95% interval excludes 0.",
        "",
    ]
    titles = [TASK_TITLES[t] for t in MAIN_TASKS]
    return md + _table(["", *titles, "all tasks"], body)


def _learned_line(groups: dict, setting: tuple, b: str, ref: tuple) -> list[str] | None:
    """One line of `_learned_paired`: IntentReact in `setting` minus `b` in `ref`."""
    if not any((OURS, setting, t) in groups for t in MAIN_TASKS) or not any(
        (b, ref, t) in groups for t in MAIN_TASKS
    ):
        return None
    cells = []
    for task in (*MAIN_TASKS, None):
        tasks = MAIN_TASKS if task is None else (task,)
        ours = [r for t in tasks for r in groups.get((OURS, setting, t), [])]
        theirs = [r for t in tasks for r in groups.get((b, ref, t), [])]
        if not ours or not theirs:
            cells.append(DASH)
            continue
        try:
            sr, spl = (paired_difference(ours, theirs, m, intersect=True) for m in PAIRED)
        except ValueError:  # no episode in common
            cells.append(DASH)
            continue
        n = f"{spl.n}" + (f", {spl.unpaired} unpaired" if spl.unpaired else "")
        cells.append(f"{_diff(sr)} / {_diff(spl)} ({n})")
    return [f"{OURS} ({_setting_label(setting)}) − {b} ({_setting_label(ref)})", *cells]
