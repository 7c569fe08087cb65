"""weights/README.md from a training summary: how the shipped checkpoints were made."""

from __future__ import annotations

import json
from pathlib import Path

from training.train import WEIGHT_NAMES

DATA_CMD = (
    "intentreact train data --seeds {seeds} -o {data_dir} --routes {routes} --states {states}"
)
TRAIN_CMD = "intentreact train run --config full"


def readme_text(summary: dict, data_report: dict | None) -> str:
    res, data, cfg = summary["results"], summary["data"], summary["config"]
    seeds = data.get("scene_seeds", [])
    dr = data_report or {}
    lines = [
        "# Shipped controller weights",
        "",
        "Trained on CPU by this repository's own pipeline (no pretrained weights are downloaded).",
        "Retrain everything with two commands from the repository root:",
        "",
        "```",
        DATA_CMD.format(
            seeds=dr.get("seeds", "0-199"),
            data_dir=cfg["data_dir"],
            routes=dr.get("routes", 2),
            states=dr.get("states", 100),
        ),
        TRAIN_CMD,
        "```",
        "",
        f"* Data: {data['samples']} samples from {len(seeds)} simulator scenes "
        f"(seeds {min(seeds) if seeds else '-'}..{max(seeds) if seeds else '-'}, all < 100000); "
        f"validation = the {len(data['val_scene_seeds'])} scenes "
        f"{data['val_scene_seeds'][0]}..{data['val_scene_seeds'][-1]} ({data['val_samples']} samples).",
    ]
    if dr:
        lines.append(
            f"* Data generation: {dr['seconds'] / 60:.1f} min on 2 worker processes; "
            f"failed scenes: {sorted(map(int, dr.get('failed', {}))) or 'none'}."
        )
    lines += [
        f"* Training: {summary['seconds_total'] / 60:.1f} min total on 2 CPU threads, "
        f"{summary['samples_per_s_base']:.0f} samples/s (base stage), width {cfg['width']}, "
        f"batch {cfg['batch_size']}, Adam lr {cfg['lr']} (joint fine-tune {cfg['joint_lr']}), "
        f"intent dropout {cfg.get('intent_dropout', 0)}.",
        f"* Schedule: base {cfg['base_steps']} steps; IntentReact FiLM-only {cfg['film_steps']} "
        f"+ joint {cfg['joint_steps']}; ablations FiLM-only {cfg['ablation_film_steps']} + joint "
        f"{cfg['ablation_joint_steps']}, each starting from the same base.",
        "* Loss: MSE over the 10 waypoints (x, y, cos, sin), robot frame. Curves: `loss_curves.png`.",
        "",
        "| file | conditioning | val MSE at start | after FiLM-only | final val MSE | minutes |",
        "|---|---|---|---|---|---|",
    ]
    for cond, r in res.items():
        film_only = f"{r['val_after_film_only']:.4f}" if "val_after_film_only" in r else "-"
        lines.append(
            f"| `{WEIGHT_NAMES[cond]}` | {cond} | {r['val_initial']:.4f} | {film_only} | "
            f"{r['val_final']:.4f} | {r['seconds'] / 60:.1f} |"
        )
    lines += [
        "",
        "Every checkpoint carries its model config, this data description and its metrics",
        "(`services.controller.model.load_checkpoint`).",
    ]
    return "\n".join(lines) + "\n"


def write_readme(out_dir: str | Path, data_dir: str | Path | None) -> Path:
    out = Path(out_dir)
    summary = json.loads((out / "train_summary.json").read_text())
    rep = Path(data_dir) / "data_report.json" if data_dir else None
    data_report = json.loads(rep.read_text()) if rep and rep.is_file() else None
    path = out / "README.md"
    path.write_text(readme_text(summary, data_report) + hand_written(path))
    return path


def hand_written(path: Path) -> str:
    """The `## ` sections of an existing README (closed-loop checks, run plans): readme_text
    writes none of its own, so a retrain keeps them rather than silently dropping them."""
    if not path.is_file():
        return ""
    text = path.read_text()
    at = text.find("\n## ")
    return text[at:] if at >= 0 else ""
