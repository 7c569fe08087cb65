"""Staged training of the waypoint networks, top to bottom (nanoGPT style).

1. base: conditioning "none" (the ObjectReact baseline), all parameters.
2. for IntentReact ("film") and each ablation: copy the base, train only the conditioning
   parameters with the base frozen, then fine-tune everything jointly (paper §III-C).
MSE on waypoints, Adam, batch 128; validation split by scene; loss curves as PNG.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from services.controller.model import ModelConfig, WaypointNet, load_base_into, save_checkpoint
from training.dataset import Samples, TensorData, load_dir
from training.synthetic import make_synthetic

WEIGHT_NAMES = {
    "none": "objectreact.pt",
    "film": "intentreact.pt",
    "concat": "intentreact_concat.pt",
    "sign": "intentreact_sign.pt",
    "film+dist": "intentreact_dist.pt",
}


@dataclass
class TrainConfig:
    data_dir: str | None = None  # shards from `intentreact train data`; None = synthetic
    data_pattern: str = "*.npz"  # shards of data_dir to load (DAgger round 0: "scene*.npz")
    synthetic_samples: int = 0
    width: int = 32
    blocks_per_stage: int = 3
    head_dim: int = 1024
    batch_size: int = 128
    lr: float = 7e-4  # ObjectReact's Adam rate, for the base and the FiLM-only stage
    joint_lr: float = 3.5e-4  # fine-tuning an already trained net: half the rate
    base_steps: int = 2000
    film_steps: int = 500
    joint_steps: int = 1000
    ablation_film_steps: int = 300
    ablation_joint_steps: int = 600
    ablations: tuple[str, ...] = ("concat", "sign", "film+dist")
    intent_dropout: float = 0.1  # share of batch seeing intent (0, 0): teaches "no intent known"
    # share of the batch whose intent is turned by a uniform angle within +-intent_noise_deg
    # (the intent-noise experiment's error): teaches that the intent is a direction, not a line
    intent_noise_deg: float = 0.0
    intent_noise_share: float = 0.5
    val_fraction: float = 0.15  # of scenes
    eval_every: int = 100
    threads: int = 2
    seed: int = 0
    out_dir: str = "weights"
    extra: dict = field(default_factory=dict)


_TINY = TrainConfig(
    synthetic_samples=768,
    width=8,
    blocks_per_stage=1,
    head_dim=64,
    batch_size=64,
    lr=3e-3,
    joint_lr=1.5e-3,
    base_steps=120,
    film_steps=40,
    joint_steps=80,
    ablation_film_steps=10,
    ablation_joint_steps=10,
    ablations=("concat",),
    val_fraction=0.25,
    eval_every=40,
    threads=1,  # a CI box is often shared: one thread does not oversubscribe it
    out_dir="runs/tiny",
)

CONFIGS: dict[str, TrainConfig] = {
    # CI: synthetic data, a narrow net, a few hundred steps; runs in seconds.
    "tiny": _TINY,
    # DAgger smoke (training.dagger "tiny"): the tiny net on a few simulator scenes, fewer steps
    "tiny-sim": replace(
        _TINY,
        synthetic_samples=0,
        batch_size=32,
        base_steps=80,
        film_steps=20,
        joint_steps=40,
        out_dir="runs/tiny-sim",
    ),
    # The shipped weights: simulator data, width 32; 5750 steps of 128, ~30-50 min on 2 cores.
    "full": TrainConfig(
        data_dir="data/train",
        out_dir="weights",
        base_steps=2000,
        film_steps=500,
        joint_steps=1000,
        ablation_film_steps=250,
        ablation_joint_steps=500,
        eval_every=250,
    ),
}


def split_by_scene(s: Samples, val_fraction: float) -> tuple[Samples, Samples]:
    """Last `val_fraction` of the distinct scene seeds are validation: no scene is in both."""
    scenes = np.unique(s.scene_seed)
    n_val = max(1, int(math.ceil(val_fraction * scenes.size)))
    if scenes.size < 2:
        raise ValueError(f"need samples from >= 2 scenes to split by scene, got {scenes.size}")
    val_scenes = scenes[-n_val:]
    is_val = np.isin(s.scene_seed, val_scenes)
    return s.take(~is_val), s.take(is_val)


def turn_intent(
    intent: torch.Tensor, max_deg: float, share: float, gen: torch.Generator
) -> torch.Tensor:
    """(cos, sin) intents, `share` of them turned by an angle uniform in +-`max_deg`; the
    rows with no intent, (0, 0), stay (0, 0)."""
    n = len(intent)
    angle = (torch.rand(n, generator=gen) * 2 - 1) * math.radians(max_deg)
    angle = torch.where(torch.rand(n, generator=gen) < share, angle, torch.zeros_like(angle))
    c, s = torch.cos(angle), torch.sin(angle)
    x, y = intent[:, 0], intent[:, 1]
    return torch.stack([c * x - s * y, s * x + c * y], dim=1)


def waypoint_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return torch.mean((pred - target) ** 2)


@torch.no_grad()
def evaluate(model: WaypointNet, data: TensorData, batch: int = 512) -> float:
    model.eval()
    total = 0.0
    for start in range(0, len(data), batch):
        ix = torch.arange(start, min(start + batch, len(data)))
        cmap, intent, rem, wp = data.batch(ix)
        total += float(waypoint_loss(model(cmap, intent, rem), wp)) * len(ix)
    return total / len(data)


def train_stage(
    model: WaypointNet,
    params: list[torch.nn.Parameter],
    train: TensorData,
    val: TensorData,
    steps: int,
    lr: float,
    cfg: TrainConfig,
    gen: torch.Generator,
    label: str,
) -> dict:
    """Adam on `params` only (the rest frozen), cosine-decayed lr; returns the loss history."""
    trainable = {id(p) for p in params}
    for p in model.parameters():
        p.requires_grad_(id(p) in trainable)
    opt = torch.optim.Adam(params, lr=lr)
    hist: dict = {"stage": label, "step": [], "train": [], "val_step": [], "val": []}
    hist["val_step"].append(0)
    hist["val"].append(evaluate(model, val))
    t0 = time.perf_counter()
    bar = tqdm(range(1, steps + 1), desc=f"train {label}", unit="step", disable=steps == 0)
    for step in bar:
        model.train()
        for g in opt.param_groups:  # cosine decay to 10% keeps late steps from undoing progress
            g["lr"] = lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * (step - 1) / max(1, steps))))
        ix = torch.randint(0, len(train), (cfg.batch_size,), generator=gen)
        cmap, intent, rem, wp = train.batch(ix)
        drop = torch.rand(len(ix), generator=gen) < cfg.intent_dropout
        intent = torch.where(drop[:, None], torch.zeros_like(intent), intent)
        if cfg.intent_noise_deg > 0:
            intent = turn_intent(intent, cfg.intent_noise_deg, cfg.intent_noise_share, gen)
        loss = waypoint_loss(model(cmap, intent, rem), wp)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        hist["step"].append(step)
        hist["train"].append(float(loss.detach()))
        if step % cfg.eval_every == 0 or step == steps:
            hist["val_step"].append(step)
            hist["val"].append(evaluate(model, val))
            bar.write(
                f"stage={label} step={step}/{steps} train={hist['train'][-1]:.4f} val={hist['val'][-1]:.4f}"
            )
    hist["seconds"] = time.perf_counter() - t0
    hist["samples_per_s"] = steps * cfg.batch_size / max(hist["seconds"], 1e-9)
    for p in model.parameters():
        p.requires_grad_(True)
    return hist


def plot_curves(histories: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5))
    offset = {}
    for h in histories:
        run = h["run"]
        base = offset.get(run, 0)
        ax.plot(np.array(h["step"]) + base, h["train"], alpha=0.25, lw=0.8)
        ax.plot(
            np.array(h["val_step"]) + base, h["val"], marker=".", label=f"{run}/{h['stage']} val"
        )
        offset[run] = base + (h["step"][-1] if h["step"] else 0)
    ax.set_yscale("log")
    ax.set_xlabel("step (per model, stages back to back)")
    ax.set_ylabel("waypoint MSE")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def load_samples(cfg: TrainConfig) -> tuple[Samples, dict]:
    if cfg.data_dir is None:
        s = make_synthetic(cfg.synthetic_samples, seed=cfg.seed)
        return s, {"source": "synthetic", "samples": len(s)}
    s = load_dir(cfg.data_dir, cfg.data_pattern)
    return s, {
        "source": cfg.data_dir,
        "pattern": cfg.data_pattern,
        "samples": len(s),
        "scene_seeds": sorted(set(map(int, s.scene_seed))),
    }


def run(cfg: TrainConfig) -> dict:
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()

    samples, data_desc = load_samples(cfg)
    train_s, val_s = split_by_scene(samples, cfg.val_fraction)
    data_desc["val_scene_seeds"] = sorted(set(map(int, val_s.scene_seed)))
    data_desc["train_samples"], data_desc["val_samples"] = len(train_s), len(val_s)
    train, val = TensorData(train_s), TensorData(val_s)
    print(f"data {data_desc['source']}: train={len(train)} val={len(val)}", flush=True)

    def model_cfg(cond: str) -> ModelConfig:
        return ModelConfig(
            width=cfg.width,
            blocks_per_stage=cfg.blocks_per_stage,
            head_dim=cfg.head_dim,
            conditioning=cond,
        )

    histories: list[dict] = []
    results: dict = {}

    # ---- stage 1: the base (ObjectReact) model
    base = WaypointNet(model_cfg("none"))
    h = train_stage(
        base, list(base.parameters()), train, val, cfg.base_steps, cfg.lr, cfg, gen, "base"
    )
    h["run"] = "none"
    histories.append(h)
    results["none"] = {
        "val_initial": h["val"][0],
        "val_final": h["val"][-1],
        "seconds": h["seconds"],
    }
    save_checkpoint(
        out / WEIGHT_NAMES["none"],
        base,
        data_desc,
        {**results["none"], "train_config": asdict(cfg)},
    )

    # ---- stages 2+3 for IntentReact and each ablation
    for cond in ("film", *cfg.ablations):
        film_steps = cfg.film_steps if cond == "film" else cfg.ablation_film_steps
        joint_steps = cfg.joint_steps if cond == "film" else cfg.ablation_joint_steps
        model = WaypointNet(model_cfg(cond))
        load_base_into(model, base.state_dict())
        h1 = train_stage(
            model,
            model.conditioning_parameters(),
            train,
            val,
            film_steps,
            cfg.lr,
            cfg,
            gen,
            "film-only",
        )
        h2 = train_stage(
            model,
            list(model.parameters()),
            train,
            val,
            joint_steps,
            cfg.joint_lr,
            cfg,
            gen,
            "joint",
        )
        h1["run"] = h2["run"] = cond
        histories += [h1, h2]
        results[cond] = {
            "val_initial": h1["val"][0],
            "val_after_film_only": h1["val"][-1],
            "val_final": h2["val"][-1],
            "seconds": h1["seconds"] + h2["seconds"],
        }
        save_checkpoint(
            out / WEIGHT_NAMES[cond],
            model,
            data_desc,
            {**results[cond], "train_config": asdict(cfg)},
        )

    plot_curves(histories, out / "loss_curves.png")
    summary = {
        "results": results,
        "data": data_desc,
        "seconds_total": time.perf_counter() - t_start,
        "samples_per_s_base": histories[0]["samples_per_s"],
        "config": asdict(cfg),
    }
    (out / "train_summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def get_config(name: str, **overrides: object) -> TrainConfig:
    if name not in CONFIGS:
        raise ValueError(f"unknown training config {name!r}: choose one of {sorted(CONFIGS)}")
    return replace(CONFIGS[name], **{k: v for k, v in overrides.items() if v is not None})
