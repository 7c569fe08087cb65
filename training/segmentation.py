"""Class-agnostic instance segmentation for estimated perception, top to bottom (nanoGPT style):
render version-2 training scenes at both camera heights, label foreground and instance
boundaries from the simulator's instance image, train a small U-Net with two heads at half
resolution (the trunk), then a full-resolution refinement stage on top of it, export it to ONNX
for services.perception.estimated.segmentation (which runs it without torch).

    intentreact train seg --config full          # weights/seg/segmenter.onnx + record
    intentreact train seg --init-from weights/seg/trunk/segmenter.pt   # refinement stage only
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from tqdm import tqdm

from services.perception.estimated.segmentation import (
    IN_CHANNELS,
    INPUT_SHAPE,
    TRUNK_SHAPE,
    instances_from_maps,
    preprocess,
    subsample,
)
from services.perception.estimated.segmentation_metrics import object_scores, pool_scores
from shared.conventions import training_seeds

ONNX_FILE = "segmenter.onnx"
CHECKPOINT_FILE = "segmenter.pt"
RECORD_FILE = "segmenter_record.json"
ROBOT_CAMERA_HEIGHT = 0.4  # metres; the mapping camera's comes from SimConfig


@dataclass(frozen=True)
class SegConfig:
    train_seeds: str = "0-127"  # version-2 training scenes (< 100000)
    val_seeds: str = "900-909"  # disjoint from train_seeds: loss monitor and final metrics
    route_frames: int = 4  # per scene and camera height, along an imitate teach route
    random_frames: int = 2  # per scene and camera height, random free pose and heading
    widths: tuple[int, ...] = (16, 32, 64, 96)  # channels per U-Net level, half res first
    batch_size: int = 8
    steps: int = 6000  # trunk: the U-Net alone, at half resolution
    lr: float = 2e-3
    # the full-resolution refinement stage: its width (0: none, the trunk's half-resolution
    # maps are the output), steps and rate; it starts from the trained trunk
    refine: int = 8
    refine_steps: int = 2000
    refine_lr: float = 1e-3
    init_from: str = ""  # a trunk checkpoint (segmenter.pt): skip the trunk's training
    boundary_weight: float = 2.0  # boundary BCE counts this much more than foreground BCE
    boundary_pos_weight: float = 3.0  # boundary pixels are a few % of the image: weigh them up
    eval_every: int = 200
    threads: int = 1
    seed: int = 0
    out_dir: str = "weights/seg"

    def __post_init__(self) -> None:
        train, val = training_seeds(self.train_seeds), training_seeds(self.val_seeds)
        if set(train) & set(val):
            raise ValueError(
                f"SegConfig val_seeds={self.val_seeds!r} overlap train_seeds={self.train_seeds!r}"
            )
        if not self.widths or min(self.widths) < 1:
            raise ValueError(f"SegConfig.widths={self.widths!r}: one or more positive widths")
        down = 2 ** (len(self.widths) - 1)
        if TRUNK_SHAPE[0] % down or TRUNK_SHAPE[1] % down:
            raise ValueError(
                f"SegConfig.widths={self.widths!r}: {len(self.widths) - 1} poolings need "
                f"{TRUNK_SHAPE} divisible by {down}"
            )
        if self.route_frames + self.random_frames < 1:
            raise ValueError("SegConfig route_frames + random_frames must be >= 1")
        if self.refine < 0 or self.steps < 0 or self.refine_steps < 0:
            raise ValueError(
                f"SegConfig refine={self.refine!r}, steps={self.steps!r} and "
                f"refine_steps={self.refine_steps!r} must be >= 0"
            )

    @property
    def out_shape(self) -> tuple[int, int]:
        """(rows, cols) of the logits and labels: the input's with refinement, else half."""
        return INPUT_SHAPE if self.refine else TRUNK_SHAPE


CONFIGS: dict[str, SegConfig] = {
    # CI: one training scene (4 frames), a 3-level net of width 4, 40 + 20 steps; seconds on
    # one thread.
    "tiny": SegConfig(
        train_seeds="0",
        val_seeds="900",
        route_frames=0,
        random_frames=2,
        widths=(4, 8, 16),
        batch_size=4,
        steps=40,
        lr=1e-2,
        refine=4,
        refine_steps=20,
        refine_lr=1e-2,
        eval_every=20,
        out_dir="runs/seg-tiny",
    ),
    # The shipped model: 128 scenes x 2 heights x 6 frames = 1,536 frames; the trunk 6000 steps
    # of 8 (~31 epochs, ~0.6 s a step on one thread), the refinement 2000 (~1 s a step).
    "full": SegConfig(),
}


def get_config(name: str, **overrides: object) -> SegConfig:
    if name not in CONFIGS:
        raise ValueError(f"unknown segmentation config {name!r}: choose one of {sorted(CONFIGS)}")
    return replace(CONFIGS[name], **{k: v for k, v in overrides.items() if v is not None})


# ---- labels -------------------------------------------------------------------------------


def seg_labels(
    instances: np.ndarray, structure_ids: tuple[int, ...], shape: tuple[int, int] = INPUT_SHAPE
) -> np.ndarray:
    """(H, W) instance ids -> (2, *shape) uint8 (foreground, boundary)."""
    return labels_from_ids(subsample(instances, shape), structure_ids)


def labels_from_ids(ids: np.ndarray, structure_ids: tuple[int, ...]) -> np.ndarray:
    """(h, w) ids -> (2, h, w) uint8: foreground = any id that is not 0 and not structure;
    boundary = foreground pixels whose right or lower neighbour has another id, one pixel per
    id change. With both sides marked (a 2 px band) the post-processing of perfect maps finds
    0.76 / 0.65 of the validation masks (1.3 m / 0.4 m camera); with one side 0.82 / 0.75:
    thin parts (door-frame sides, far wall segments) keep a seed. Those figures are at half
    resolution; at the camera's own, 0.89 / 0.88."""
    fg = ~np.isin(ids, np.asarray((0, *structure_ids)))  # (h, w)
    edge = np.zeros_like(fg)
    edge[:, :-1] |= ids[:, 1:] != ids[:, :-1]
    edge[:-1, :] |= ids[1:, :] != ids[:-1, :]
    return np.stack([fg, edge & fg]).astype(np.uint8)


# ---- data ---------------------------------------------------------------------------------


@dataclass
class Frames:
    x: np.ndarray  # (N, 5, H, W) float16 network input
    # per output shape (half and full resolution): (N, 2, h, w) uint8 foreground, boundary
    y: dict[tuple[int, int], np.ndarray]
    y_mirror: dict[tuple[int, int], np.ndarray]  # of the mirrored frame (boundary is one-sided)
    instances: np.ndarray  # (N, H, W) int32 GT at camera resolution (validation scoring)
    camera_height: np.ndarray  # (N,) metres
    scene_seed: np.ndarray  # (N,)
    structure_ids: dict[int, tuple[int, ...]]  # per scene seed


def _free_poses(geo, rng: np.random.Generator, n: int, clearance: float = 0.25) -> np.ndarray:
    nodes = np.nonzero(geo.clearance[geo.cells[:, 0], geo.cells[:, 1]] >= clearance)[0]
    xy = geo.xy_of(rng.choice(nodes, size=n))
    return np.column_stack([xy, rng.uniform(-math.pi, math.pi, n)])  # (n, 3)


def _teach_route(scene, geo) -> np.ndarray:
    """(M, 3) poses of the scene's first imitate teach route; (0, 3) when it has none."""
    from services.sim.episodes import EpisodeError, make_episodes

    try:
        return make_episodes(scene.seed, "imitate", 1, geodesic=geo)[0].teach_route
    except EpisodeError:
        return np.zeros((0, 3))


def _route_poses(route: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """n poses along `route`, headings jittered by up to 20 deg (none if the route is empty)."""
    if len(route) == 0 or n == 0:
        return np.zeros((0, 3))
    poses = route[rng.integers(0, len(route), n)].copy()
    poses[:, 2] += rng.uniform(-math.radians(20), math.radians(20), n)
    return poses


def scene_observations(seed: int, cfg: SegConfig) -> tuple[list, tuple[int, ...]]:
    """Every camera frame (services.sim.world.Observation) drawn in version-2 scene `seed`
    (deterministic in seed and cfg), and the scene's structure ids."""
    from services.sim.geodesic import Geodesic
    from services.sim.scene import generate_scene
    from services.sim.world import Simulator

    scene = generate_scene(seed, version=2)
    geo, sim = Geodesic(scene), Simulator(scene)
    rng = np.random.default_rng([seed, 11])
    route = _teach_route(scene, geo) if cfg.route_frames else np.zeros((0, 3))
    out = []
    try:
        for h in (sim.cfg.map_camera_height, ROBOT_CAMERA_HEIGHT):
            poses = _route_poses(route, rng, cfg.route_frames)
            n_random = cfg.route_frames + cfg.random_frames - len(poses)
            poses = np.concatenate([poses, _free_poses(geo, rng, n_random)])
            out += [sim.render(pose=pose, camera_height=h) for pose in poses]
    finally:
        sim.close()
    return out, tuple(scene.structure_ids)


def render_frames(seeds: list[int], cfg: SegConfig, label: str) -> Frames:
    rows, seed_of, structure = [], [], {}
    shapes = (TRUNK_SHAPE, INPUT_SHAPE)
    for seed in tqdm(seeds, desc=f"render {label}", unit="scene"):
        obs, structure[seed] = scene_observations(seed, cfg)
        for o in obs:
            x = preprocess(o.rgb, o.depth, o.camera_height, o.intrinsics)
            ids = [subsample(o.instances, shape) for shape in shapes]
            y = [labels_from_ids(i, structure[seed]) for i in ids]
            y_mirror = [labels_from_ids(i[:, ::-1], structure[seed]) for i in ids]
            rows.append((x.astype(np.float16), y, y_mirror, o.instances, o.camera_height))
        seed_of += [seed] * len(obs)
    return Frames(
        x=np.stack([r[0] for r in rows]),
        y={s: np.stack([r[1][k] for r in rows]) for k, s in enumerate(shapes)},
        y_mirror={s: np.stack([r[2][k] for r in rows]) for k, s in enumerate(shapes)},
        instances=np.stack([r[3] for r in rows]),
        camera_height=np.array([r[4] for r in rows]),
        scene_seed=np.array(seed_of),
        structure_ids=structure,
    )


# ---- model --------------------------------------------------------------------------------


def _block(c_in: int, c_out: int) -> nn.Sequential:
    """Two 3x3 conv + BatchNorm + ReLU (BatchNorm folds into the convs at export)."""
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
        nn.Conv2d(c_out, c_out, 3, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


class SegNet(nn.Module):
    """U-Net at half the input's resolution: len(widths) levels, max-pool down, transposed-conv
    up, skip concatenation, two 1x1 heads (foreground and boundary logits). With `refine` > 0 a
    full-resolution stage adds to those maps, upsampled, a correction from the trunk's last
    features and the full-resolution input (its head starts at zero: a refined net starts as
    its trunk)."""

    def __init__(self, widths: tuple[int, ...], refine: int = 0) -> None:
        super().__init__()
        self.widths, self.refine = tuple(widths), refine
        c_in = (IN_CHANNELS, *self.widths[:-1])
        self.down = nn.ModuleList(_block(a, b) for a, b in zip(c_in, self.widths, strict=True))
        pairs = list(zip(self.widths[1:], self.widths[:-1], strict=True))  # (deeper, shallower)
        self.up = nn.ModuleList(nn.ConvTranspose2d(a, b, 2, stride=2) for a, b in pairs)
        self.merge = nn.ModuleList(_block(2 * b, b) for _, b in pairs)
        self.head = nn.Conv2d(self.widths[0], 2, 1)
        # fixed 2x2 stride-2 resampling of the input, as preprocess() resamples a frame: RGB
        # by area (the mean), depth and height by nearest (the top-left pixel)
        halve = torch.zeros(IN_CHANNELS, 1, 2, 2)
        halve[:3] = 0.25
        halve[3:, 0, 0, 0] = 1.0
        self.register_buffer("halve", halve, persistent=False)
        # nearest 2x upsampling of the two maps, as a fixed transposed convolution
        self.register_buffer("twice", torch.ones(2, 1, 2, 2), persistent=False)
        if refine:
            self.stem = _block(IN_CHANNELS, refine)
            self.up_full = nn.ConvTranspose2d(self.widths[0], refine, 2, stride=2)
            self.merge_full = _block(2 * refine, refine)
            self.head_full = nn.Conv2d(refine, 2, 1)
            nn.init.zeros_(self.head_full.weight)
            nn.init.zeros_(self.head_full.bias)

    def forward(self, x: torch.Tensor, trunk_only: bool = False) -> torch.Tensor:
        """(B, 5, H, W) -> (B, 2, H, W) logits, or (B, 2, H/2, W/2) without refinement or with
        `trunk_only`."""
        assert x.shape[1] == IN_CHANNELS, f"input channels {x.shape[1]} != {IN_CHANNELS}"
        full = x
        x = F.conv2d(full, self.halve, stride=2, groups=IN_CHANNELS)  # (B, 5, H/2, W/2)
        skips = []
        for i, block in enumerate(self.down):  # level i: (B, widths[i], h / 2**i, w / 2**i)
            x = block(x if i == 0 else F.max_pool2d(x, 2))
            skips.append(x)
        for i in reversed(range(len(self.up))):
            x = self.merge[i](torch.cat([self.up[i](x), skips[i]], dim=1))  # (B, widths[i], ..)
        coarse = self.head(x)  # (B, 2, H/2, W/2): foreground, boundary logits
        if not self.refine or trunk_only:
            return coarse
        fine = self.merge_full(torch.cat([self.up_full(x), self.stem(full)], dim=1))
        upsampled = F.conv_transpose2d(coarse, self.twice, stride=2, groups=2)
        return upsampled + self.head_full(fine)  # (B, 2, H, W)


def seg_loss(logits: torch.Tensor, y: torch.Tensor, cfg: SegConfig) -> torch.Tensor:
    y = y.float()  # (B, 2, h, w)
    fg = F.binary_cross_entropy_with_logits(logits[:, 0], y[:, 0])
    pos = torch.tensor(cfg.boundary_pos_weight)
    bd = F.binary_cross_entropy_with_logits(logits[:, 1], y[:, 1], pos_weight=pos)
    return fg + cfg.boundary_weight * bd


@torch.no_grad()
def predict(model: SegNet, x: np.ndarray, batch: int = 16, trunk_only: bool = False) -> np.ndarray:
    """(N, 5, H, W) inputs -> (N, 2, h, w) float32 logits."""
    model.eval()
    out = [
        model(torch.from_numpy(x[i : i + batch].astype(np.float32)), trunk_only=trunk_only)
        for i in range(0, len(x), batch)
    ]
    return torch.cat(out).numpy()


def val_loss(model: SegNet, val: Frames, cfg: SegConfig, trunk_only: bool = False) -> float:
    logits = torch.from_numpy(predict(model, val.x, trunk_only=trunk_only))
    return float(seg_loss(logits, torch.from_numpy(val.y[tuple(logits.shape[2:])]), cfg))


def val_metrics(logits: np.ndarray, val: Frames) -> dict:
    """Pooled mean best IoU / recall@0.5 / precision@0.5 per camera height."""
    per_height: dict[float, list] = {}
    for i, out in enumerate(logits):
        pred = instances_from_maps(out[0], out[1], val.instances[i].shape)
        gt_structure = val.structure_ids[int(val.scene_seed[i])]
        score = object_scores(pred, val.instances[i], gt_structure)
        per_height.setdefault(float(val.camera_height[i]), []).append(score)
    return {f"{h:.1f}m": asdict(pool_scores(s)) | {"frames": len(s)} for h, s in per_height.items()}


# ---- export -------------------------------------------------------------------------------


def export_onnx(model: SegNet, path: Path) -> Path:
    """The net in eval mode (BatchNorm statistics frozen) for a (1, 5, 240, 320) input."""
    model.eval()
    example = torch.zeros(1, IN_CHANNELS, *INPUT_SHAPE)
    torch.onnx.export(
        model,
        (example,),
        str(path),
        input_names=["input"],
        output_names=["logits"],
        dynamo=True,
        external_data=False,
    )
    return path


def load_checkpoint(path: Path) -> SegNet:
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    model = SegNet(tuple(ckpt["widths"]), int(ckpt.get("refine", 0)))
    model.load_state_dict(ckpt["state_dict"])
    return model.eval()


def _load_trunk(model: SegNet, path: Path) -> None:
    """The trunk's weights from a checkpoint of the same widths; the refinement stays new."""
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    if tuple(ckpt["widths"]) != model.widths:
        raise ValueError(
            f"trunk checkpoint {path} has widths {tuple(ckpt['widths'])}, the config {model.widths}"
        )
    trunk = {k: v for k, v in ckpt["state_dict"].items() if k.split(".")[0] in _TRUNK_PARTS}
    missing, unexpected = model.load_state_dict(trunk, strict=False)
    assert not unexpected and all(k.split(".")[0] not in _TRUNK_PARTS for k in missing), missing


_TRUNK_PARTS = ("down", "up", "merge", "head")


# ---- training -----------------------------------------------------------------------------


def _train_phase(
    model: SegNet,
    params: list[nn.Parameter],
    train: Frames,
    val: Frames,
    cfg: SegConfig,
    phase: str,
    history: dict,
    gen: torch.Generator,
) -> None:
    """`steps` Adam steps on `params`, cosine-decayed to 10 % of the phase's rate; appends the
    mean training loss since the last evaluation and the validation loss to `history`."""
    trunk_only = phase == "trunk"
    steps, lr = (cfg.steps, cfg.lr) if trunk_only else (cfg.refine_steps, cfg.refine_lr)
    shape = TRUNK_SHAPE if trunk_only else INPUT_SHAPE
    x_all = torch.from_numpy(train.x)
    y_all, y_mirror_all = torch.from_numpy(train.y[shape]), torch.from_numpy(train.y_mirror[shape])
    opt = torch.optim.Adam(params, lr=lr)
    first = history["step"][-1]
    since: list[float] = []
    bar = tqdm(range(1, steps + 1), desc=f"train seg {phase}", unit="step")
    for step in bar:
        model.train()
        for g in opt.param_groups:  # cosine decay to 10% of the rate
            g["lr"] = lr * (0.1 + 0.45 * (1 + math.cos(math.pi * (step - 1) / steps)))
        ix = torch.randint(0, len(x_all), (cfg.batch_size,), generator=gen)
        flip = torch.rand(len(ix), generator=gen)[:, None, None, None] < 0.5  # rooms have no side
        x = torch.where(flip, x_all[ix].float().flip(-1), x_all[ix].float())  # (B, 5, H, W)
        y = torch.where(flip, y_mirror_all[ix], y_all[ix])  # (B, 2, h, w)
        loss = seg_loss(model(x, trunk_only=trunk_only), y, cfg)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        since.append(float(loss.detach()))
        if step % cfg.eval_every == 0 or step == steps:
            history["step"].append(first + step)
            history["phase"].append(phase)
            history["train"].append(float(np.mean(since)))
            history["val"].append(val_loss(model, val, cfg, trunk_only=trunk_only))
            since = []
            bar.write(
                f"{phase} step={step} train={history['train'][-1]:.4f} val={history['val'][-1]:.4f}"
            )


def run(cfg: SegConfig) -> dict:
    if cfg.init_from and not Path(cfg.init_from).is_file():
        raise ValueError(f"SegConfig.init_from={cfg.init_from!r}: no such trunk checkpoint")
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    t_start = time.perf_counter()

    train = render_frames(training_seeds(cfg.train_seeds), cfg, "train")
    val = render_frames(training_seeds(cfg.val_seeds), cfg, "val")
    t_data = time.perf_counter() - t_start
    data_desc = {
        "scene_version": 2,
        "train_seeds": cfg.train_seeds,
        "val_seeds": cfg.val_seeds,
        "train_frames": len(train.x),
        "val_frames": len(val.x),
        "camera_heights": sorted(set(map(float, train.camera_height))),
        "frames_per_scene_and_height": f"{cfg.route_frames} along a teach route, "
        f"{cfg.random_frames} at random free poses (random heading)",
        "foreground_fraction": float(train.y[INPUT_SHAPE][:, 0].mean()),
        "boundary_fraction": float(train.y[cfg.out_shape][:, 1].mean()),
        "render_minutes": t_data / 60,
    }
    print(f"data: train={len(train.x)} val={len(val.x)} frames, {t_data:.0f} s", flush=True)

    model = SegNet(cfg.widths, cfg.refine)
    n_params = sum(p.numel() for p in model.parameters())
    trunk = [p for n, p in model.named_parameters() if n.split(".")[0] in _TRUNK_PARTS]
    # train: the mean batch loss since the previous evaluation (at step 0: none yet)
    history: dict = {"step": [0], "phase": ["start"], "train": [None]}
    t_train = time.perf_counter()
    if cfg.init_from:
        _load_trunk(model, Path(cfg.init_from))
        history["val"] = [val_loss(model, val, cfg)]
    else:
        history["val"] = [val_loss(model, val, cfg, trunk_only=True)]
        _train_phase(model, trunk, train, val, cfg, "trunk", history, gen)
    if cfg.refine:
        everything = list(model.parameters())
        _train_phase(model, everything, train, val, cfg, "refine", history, gen)
    train_seconds = time.perf_counter() - t_train

    model.eval()
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "widths": list(cfg.widths),
            "refine": cfg.refine,
            "state_dict": model.state_dict(),
            "config": asdict(cfg),
        },
        out / CHECKPOINT_FILE,
    )
    export_onnx(model, out / ONNX_FILE)
    metrics = val_metrics(predict(model, val.x), val)
    record = {
        "config": asdict(cfg),
        "data": data_desc,
        "model": {
            "widths": list(cfg.widths),
            "refine": cfg.refine,
            "parameters": n_params,
            "input": [IN_CHANNELS, *INPUT_SHAPE],
            "output": [2, *cfg.out_shape],
        },
        "loss": history,
        "val_metrics": metrics,
        "train_minutes": train_seconds / 60,
        "minutes": (time.perf_counter() - t_start) / 60,
        "files": {"onnx": ONNX_FILE, "checkpoint": CHECKPOINT_FILE},
    }
    (out / RECORD_FILE).write_text(json.dumps(record, indent=1))
    return record
