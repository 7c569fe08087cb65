"""Waypoint network: costmap goal encoder + optional intent conditioning (FiLM) + waypoint head.

One file, nanoGPT style. `conditioning` picks the variant: "none" (the ObjectReact baseline),
"film" (IntentReact), "concat", "sign" and "film+dist" (the paper's ablations).
"""

from __future__ import annotations

import warnings
import weakref
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
import torch.nn as nn
import torch.nn.functional as F

CONDITIONINGS = ("none", "film", "concat", "sign", "film+dist")
CHECKPOINT_FORMAT = 1


@dataclass
class ModelConfig:
    width: int = 32  # encoder channels of the first stage; 64 is the ObjectReact shape, 32 is ~2x faster on CPU
    in_channels: int = 8  # costmap encoding channels
    n_waypoints: int = 10  # 0.2 m apart: a 2 m horizon
    conditioning: str = "none"
    blocks_per_stage: int = 3  # ResNet basic blocks per stage (ObjectReact: 3 + 3)
    head_dim: int = 1024  # pooled features -> linear to head_dim -> 256 -> 32 -> waypoints
    film_hidden: int = 64  # FiLM MLP hidden size: z is 2-3 numbers, so this is plenty
    dist_scale: float = 10.0  # metres: remaining distance / dist_scale is the film+dist extra input

    def __post_init__(self) -> None:
        if self.conditioning not in CONDITIONINGS:
            raise ValueError(f"conditioning={self.conditioning!r}: choose one of {CONDITIONINGS}")
        if self.width < 8 or self.width % 8:
            raise ValueError(f"width={self.width}: use a multiple of 8 (GroupNorm uses 8 groups)")
        if self.n_waypoints < 1:
            raise ValueError(f"n_waypoints={self.n_waypoints} must be >= 1")

    @property
    def feature_channels(self) -> int:
        return 2 * self.width

    @property
    def intent_dim(self) -> int:
        return 3 if self.conditioning == "film+dist" else 2


def _norm(c: int) -> nn.Module:
    # GroupNorm, not BatchNorm: batch-1 inference needs no running statistics, and a frozen
    # base cannot drift through running-stat updates during the FiLM-only stage.
    return nn.GroupNorm(8, c)


class BasicBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.n1 = _norm(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.n2 = _norm(c_out)
        self.skip = (
            nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=False), _norm(c_out))
            if stride != 1 or c_in != c_out
            else nn.Identity()
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.n1(self.conv1(x)))
        y = self.n2(self.conv2(y))
        return F.relu(y + self.skip(x))


class GoalEncoder(nn.Module):
    """Small ResNet: 7x7/2 conv, maxpool, blocks of width, blocks of 2*width (first stride 2)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        w = cfg.width
        self.stem = nn.Sequential(
            nn.Conv2d(cfg.in_channels, w, 7, 2, 3, bias=False),
            _norm(w),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2, 1),
        )
        stage1 = [BasicBlock(w, w, 1) for _ in range(cfg.blocks_per_stage)]
        stage2 = [BasicBlock(w, 2 * w, 2)] + [
            BasicBlock(2 * w, 2 * w, 1) for _ in range(cfg.blocks_per_stage - 1)
        ]
        self.blocks = nn.Sequential(*stage1, *stage2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.blocks(self.stem(x))  # (B, 8, 60, 80) -> (B, 2w, 8, 10)


class FiLM(nn.Module):
    """z -> (gamma, beta) per channel; the last layer starts at zero so gamma = 1, beta = 0 exactly."""

    def __init__(self, z_dim: int, channels: int, hidden: int) -> None:
        super().__init__()
        self.channels = channels
        self.mlp = nn.Sequential(
            nn.Linear(z_dim, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, 2 * channels)
        )
        nn.init.zeros_(self.mlp[2].weight)
        nn.init.zeros_(self.mlp[2].bias)

    def forward(self, feats: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        gb = self.mlp(z)  # (B, 2C)
        gamma = 1.0 + gb[:, : self.channels, None, None]  # (B, C, 1, 1)
        beta = gb[:, self.channels :, None, None]
        return gamma * feats + beta


class WaypointNet(nn.Module):
    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        c = cfg.feature_channels
        self.encoder = GoalEncoder(cfg)
        self.film = (
            FiLM(cfg.intent_dim, c, cfg.film_hidden)
            if cfg.conditioning in ("film", "sign", "film+dist")
            else None
        )
        self.proj = nn.Linear(c, cfg.head_dim)
        # concat: [pooled, z] @ W = pooled @ W_f + z @ W_z; W_z is its own zero-initialised
        # layer so the variant starts equal to the base and can be trained alone in stage 2.
        self.intent_proj = (
            nn.Linear(2, cfg.head_dim, bias=False) if cfg.conditioning == "concat" else None
        )
        if self.intent_proj is not None:
            nn.init.zeros_(self.intent_proj.weight)
        self.head = nn.Sequential(
            nn.ReLU(inplace=True),
            nn.Linear(cfg.head_dim, 256),
            nn.ReLU(inplace=True),
            nn.Linear(256, 32),
            nn.ReLU(inplace=True),
            nn.Linear(32, cfg.n_waypoints * 4),
        )

    def conditioning_parameters(self) -> list[nn.Parameter]:
        """Parameters the FiLM-only stage trains (empty for the baseline)."""
        mods = [m for m in (self.film, self.intent_proj) if m is not None]
        return [p for m in mods for p in m.parameters()]

    def intent_input(self, intent: torch.Tensor, remaining: torch.Tensor | None) -> torch.Tensor:
        """The conditioning vector the variant sees, from intent (B, 2) and remaining metres (B,)."""
        if self.cfg.conditioning == "sign":
            return torch.sign(intent)
        if self.cfg.conditioning == "film+dist":
            assert remaining is not None, "film+dist needs the remaining distance"
            return torch.cat([intent, (remaining / self.cfg.dist_scale)[:, None]], dim=1)
        return intent

    def forward(
        self,
        costmap: torch.Tensor,
        intent: torch.Tensor | None = None,
        remaining: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """costmap (B, 8, 60, 80), intent (B, 2) as (cos, sin), remaining (B,) -> waypoints (B, N, 4)."""
        b = costmap.shape[0]
        feats = self.encoder(costmap)  # (B, C, h, w)
        if self.cfg.conditioning != "none":
            assert intent is not None and intent.shape == (b, 2), "this variant needs intent (B, 2)"
            z = self.intent_input(intent, remaining)
        if self.film is not None:
            feats = self.film(feats, z)
        x = self.proj(feats.mean(dim=(2, 3)))  # global mean pooling -> (B, head_dim)
        if self.intent_proj is not None:
            x = x + self.intent_proj(z)
        out = self.head(x).view(b, self.cfg.n_waypoints, 4)
        # Predict position deltas and cumulatively sum them into waypoints (as GNM/ViNT do), and
        # L2-normalise the heading pair so it is a valid (cos, sin).
        xy = torch.cumsum(out[..., :2], dim=1)
        heading = F.normalize(out[..., 2:], dim=-1, eps=1e-6)
        return torch.cat([xy, heading], dim=-1)  # (B, N, 4)


def n_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def load_base_into(model: WaypointNet, base_state: dict[str, torch.Tensor]) -> None:
    """Copy a baseline's weights into a conditioned model; only conditioning params stay new."""
    missing, unexpected = model.load_state_dict(base_state, strict=False)
    cond = {n for n, _ in model.named_parameters() if n.startswith(("film.", "intent_proj."))}
    assert not unexpected, f"unexpected keys from base: {unexpected}"
    assert set(missing) <= cond, f"base lacks non-conditioning keys: {set(missing) - cond}"


@dataclass
class Checkpoint:
    config: ModelConfig
    state_dict: dict[str, torch.Tensor]
    data: dict[str, Any] = field(default_factory=dict)  # training data description
    metrics: dict[str, Any] = field(default_factory=dict)

    def build(self) -> WaypointNet:
        model = WaypointNet(self.config)
        model.load_state_dict(self.state_dict)
        return model.eval()


def save_checkpoint(path: str | Path, model: WaypointNet, data: dict, metrics: dict) -> None:
    """Write config + weights + data description + metrics (plain tensors and containers only)."""
    payload = {
        "format": CHECKPOINT_FORMAT,
        "model_args": asdict(model.cfg),
        "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "data": data,
        "metrics": metrics,
    }
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    torch.save(payload, path)


def load_checkpoint(path: str | Path) -> Checkpoint:
    """Read a checkpoint written by `save_checkpoint`; weights_only=True admits no arbitrary objects."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"checkpoint {p} not found: train one with `intentreact train run`")
    try:
        payload = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # any decode failure: say which file and why
        raise ValueError(
            f"checkpoint {p} could not be read ({exc}); retrain or re-copy it"
        ) from exc
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"checkpoint {p} is not format {CHECKPOINT_FORMAT}; retrain it")
    return Checkpoint(
        config=ModelConfig(**payload["model_args"]),
        state_dict=payload["state_dict"],
        data=payload.get("data", {}),
        metrics=payload.get("metrics", {}),
    )


_FROZEN: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # model -> (versions, frozen)


def frozen(model: WaypointNet) -> torch.jit.ScriptModule:
    """`model` traced and frozen for batch-1 inference: made once per model, and again when
    its weights have changed in place since (each parameter's version counter). Tracing
    records the same operations in the same order and freezing inlines the weights as
    constants, so the waypoints equal the module's bit for bit; what goes is the Python of
    the module calls (about a third of the inference on one thread, docs/performance.md)."""
    versions = tuple(p._version for p in model.parameters())
    hit = _FROZEN.get(model)
    if hit is not None and hit[0] == versions:
        return hit[1]
    cfg = model.cfg
    example = (torch.zeros(1, cfg.in_channels, 60, 80), torch.tensor([[1.0, 0.0]]), torch.zeros(1))
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore", torch.jit.TracerWarning)  # the shape asserts
        warnings.simplefilter("ignore", DeprecationWarning)  # torch.jit, on the pinned torch
        net = torch.jit.freeze(torch.jit.trace(model.eval(), example))
    _FROZEN[model] = (versions, net)
    return net


def count_summary(cfg: ModelConfig) -> str:
    m = WaypointNet(cfg)
    return f"{cfg.conditioning} width={cfg.width}: {n_params(m) / 1e6:.2f}M params"


if __name__ == "__main__":
    for w in (32, 64):
        print(count_summary(ModelConfig(width=w, conditioning="film")))
