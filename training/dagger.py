"""On-policy data aggregation (DAgger) for the intent-conditioned controller (`intentreact
train dagger`).

Round 0 is the expert data of training.data and the staged training of training.train. Each
round r >= 1 rolls the current IntentReact controller out WITH the safety layer, in lock-step
through the services' own logic (evaluation.stack / evaluation.episode), on training scenes;
records every visited state (the Guidance the controller saw, the intent it used, the true
pose); labels it with the geodesic expert from that pose (services.sim.expert.expert_labels, as the
round-0 data); writes the states as shards next to the round-0 data
(`dagger{r}-scene{seed}.npz`); and fine-tunes from the previous weights on everything so far.

After every round: closed-loop success rate (SR) on validation scenes never trained on, and the
waypoint loss on the states the controller visited there (held out: those states are never
trained on either). At the end, the ObjectReact baseline ("none") and the ablations are
fine-tuned from their round-0 weights on the same final samples with the same number of steps
as IntentReact got over all rounds, so the comparison stays fair.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from services.sim.expert import expert_labels, goal_field
from shared.mapfile import replacing
from training.data import DataConfig, data_config, pack_rows
from training.dataset import Samples, TensorData, concat, load_dir, load_shard, save_shard

ROLLOUT_TASKS = ("imitate", "alt_goal", "shortcut", "reverse", "opposite")
RECORD_FILE = "dagger_record.json"
PLOT_FILE = "dagger_sr.png"


@dataclass(frozen=True)
class DaggerConfig:
    train_config: str = "full"  # training.train config: round 0 and the fine-tuning batch etc.
    data_dir: str = "data/train_v2"  # round-0 shards (generated when missing) + on-policy shards
    out_dir: str = "runs/dagger"  # round checkpoints, record, plot, held-out on-policy states
    round0_dir: str | None = None  # a `train run` out_dir; None: out_dir/round0, trained if missing
    seeds: str = "0-399"  # training scenes (round-0 data and rollouts), all < 100000
    val_seeds: str = "900-939"  # validation scenes: never trained on, disjoint from seeds
    rounds: int = 2
    rollout_scenes: int | None = None  # training scenes rolled out per round (None: all)
    rollout_tasks: tuple[str, ...] = ROLLOUT_TASKS
    val_tasks: tuple[str, ...] = ("imitate", "opposite")
    episodes_per_task: int = 1  # per scene; opposite takes its largest offsets first (180 deg)
    max_steps: int = 300  # the benchmark's limit
    keep_every: int = 1  # record every k-th visited state (neighbouring steps are near copies)
    finetune_steps: int = 600  # per round, all parameters, from the previous round's weights
    finetune_lr: float | None = None  # None: the train config's joint_lr
    final_variants: tuple[str, ...] | None = None  # fine-tuned at the end; None: none + ablations
    final_sr: tuple[str, ...] = ("none",)  # variants whose final closed-loop SR is measured too
    workers: int = 2
    data: DataConfig = field(default_factory=lambda: data_config(2))

    def __post_init__(self) -> None:
        from services.sim.episodes import TASKS

        for name in ("rollout_tasks", "val_tasks"):
            bad = [t for t in getattr(self, name) if t not in TASKS]
            if bad or not getattr(self, name):
                raise ValueError(
                    f"DaggerConfig.{name}={getattr(self, name)!r}: choose from {TASKS}"
                )
        for name in ("rounds", "episodes_per_task", "max_steps", "keep_every", "workers"):
            if getattr(self, name) < 1:
                raise ValueError(f"DaggerConfig.{name}={getattr(self, name)!r} must be >= 1")
        if self.finetune_steps < 0:
            raise ValueError(f"DaggerConfig.finetune_steps={self.finetune_steps!r} must be >= 0")
        if self.rollout_scenes is not None and self.rollout_scenes < 1:
            raise ValueError(f"DaggerConfig.rollout_scenes={self.rollout_scenes!r} must be >= 1")
        train, val = self.train_seed_list(), self.val_seed_list()
        overlap = sorted(set(train) & set(val))
        if overlap:
            raise ValueError(
                f"DaggerConfig.val_seeds={self.val_seeds!r} overlaps seeds={self.seeds!r} at "
                f"{overlap[:5]}: validation scenes must never be trained on"
            )

    def train_seed_list(self) -> list[int]:
        from shared.conventions import training_seeds

        return training_seeds(self.seeds)

    def val_seed_list(self) -> list[int]:
        from shared.conventions import training_seeds

        # development seeds too: evaluation scenes (>= 100000) are never tuned on, and the
        # validation SR picks rounds and settings
        return training_seeds(self.val_seeds)


CONFIGS: dict[str, DaggerConfig] = {
    # CI / smoke: three version-2 scenes, one validation scene, width-8 nets; < 1 min on CPU
    "tiny": DaggerConfig(
        train_config="tiny-sim",
        data_dir="runs/dagger-tiny/data",
        out_dir="runs/dagger-tiny",
        seeds="1-3",
        val_seeds="900",
        rounds=2,
        rollout_tasks=("opposite",),  # turning round, then the route: covers imitate's states too
        val_tasks=("imitate",),
        max_steps=30,
        finetune_steps=40,
        final_variants=("none",),
        final_sr=(),
        workers=1,
        data=data_config(2, states_per_route=16, tasks=("imitate",)),
    ),
    # the intended version-2 run (weights/README.md sizes it for <= 2 h on 2 cores)
    "full": DaggerConfig(
        rollout_scenes=40,
        rollout_tasks=("imitate", "reverse", "opposite"),
        val_tasks=("imitate", "opposite"),
        keep_every=2,
        finetune_steps=300,
        data=data_config(2, states_per_route=40),
    ),
}


def get_config(name: str, **overrides: object) -> DaggerConfig:
    if name not in CONFIGS:
        raise ValueError(f"unknown DAgger config {name!r}: choose one of {sorted(CONFIGS)}")
    return replace(CONFIGS[name], **{k: v for k, v in overrides.items() if v is not None})


# ---------------------------------------------------------------- rollouts (one scene per job)


@dataclass(frozen=True)
class RolloutJob:
    seed: int
    episodes: tuple[tuple[str, int], ...]  # (task, index into make_episodes)
    checkpoint: str  # weights the controller runs
    refine: bool  # the safety layer's BEV refinement (IntentReact: on)
    data: DataConfig  # scene version, localiser
    max_steps: int
    keep_every: int
    maps_dir: str
    shard: str  # where this scene's labelled states go
    # "estimated": frames without truth, the learned-perception pipeline and its own maps
    perception: str = "gt"
    place: str = "gt"  # estimated perception's localiser: "gt" (GT-PR) | "vlad" (VLAD-PR)


def episode_indices(task: str, n: int) -> list[int]:
    """Opposite's index picks its start offset: the hardest (180, 150 deg ...) first."""
    from services.sim.episodes import OPPOSITE_OFFSETS_DEG

    if task == "opposite":
        k = len(OPPOSITE_OFFSETS_DEG)
        return [(k - 1 - i) % k + k * (i // k) for i in range(n)]
    return list(range(n))


class _Cache:
    """Per-process: one scene (simulator, geodesic, episodes) and the loaded networks."""

    def __init__(self) -> None:
        self.key: tuple[int, int] | None = None
        self.models: dict[str, torch.nn.Module] = {}

    def scene(self, seed: int, version: int):
        from services.sim.geodesic import Geodesic
        from services.sim.scene import generate_scene
        from services.sim.world import Simulator

        if self.key != (seed, version):
            if self.key is not None:
                self.sim.close()
            self.key = (seed, version)
            self.scene_obj = generate_scene(seed, version)
            self.sim, self.geo = Simulator(self.scene_obj), Geodesic(self.scene_obj)
        return self.scene_obj, self.sim, self.geo

    def model(self, path: str) -> torch.nn.Module:
        from services.controller.model import load_checkpoint

        if path not in self.models:
            self.models[path] = load_checkpoint(path).build().eval()
        return self.models[path]


_CACHE = _Cache()


class Recorder:
    """Wraps the in-process stack for `run_episode`: keeps, per frame, the Guidance the
    controller saw, the intent it used and the frame's true pose, and nothing else (the stack's
    own log would hold every camera frame of the episode). A frame without a pose (estimated
    perception) takes the pose of the simulator's truth published just before it."""

    def __init__(self, stack) -> None:
        self.stack = stack
        self.rows: list[tuple] = []  # (guidance, intent used, pose)
        self.truth_pose: tuple | None = None

    def publish(self, key: str, msg, now: float | None = None) -> list:
        from shared.messages import CameraFrame, Guidance, SimTruth, Waypoints

        if isinstance(msg, SimTruth):
            self.truth_pose = tuple(msg.pose)
        out = self.stack.publish(key, msg, now)
        self.stack.log.clear()
        g = next((m for _, m in out if isinstance(m, Guidance)), None)
        wp = next((m for _, m in out if isinstance(m, Waypoints)), None)
        if g is not None and isinstance(msg, CameraFrame):
            pose = msg.pose if msg.pose is not None else self.truth_pose
            if pose is None:
                raise RuntimeError("a frame without a pose and no simulator truth before it")
            intent = tuple(wp.intent) if wp is not None else (0.0, 0.0)
            self.rows.append((g, intent, np.asarray(pose, np.float64)))
        return out


def rollout_stack(
    method, map_path: Path, goal_object: int, scene, cfg: DataConfig, model, job=None
):
    """evaluation.stack.build_stack with the candidate network, perception set up for the
    scene's version (its structure ids, the data's localiser) as the training data saw it, or
    the learned-perception pipeline when the job asks for it."""
    from evaluation.stack import StackOptions, build_stack

    est = {}
    if job is not None and job.perception == "estimated":
        est = {"perception": "estimated", "place": job.place}
    opts = StackOptions(
        threads=1,
        structure_ids=tuple(scene.structure_ids),
        localize=cfg.localizer,
        scene_version=scene.version,
        **est,
    )
    return build_stack(method, map_path, goal_object, opts, model=model)


def _episode_map(job: RolloutJob, sim, scene, ep) -> tuple[Path, int]:
    """The episode's teach-run map (built on first use) and its goal object in that map."""
    from training.data import build_route_map

    if job.perception == "estimated":
        from evaluation.estimated_map import estimated_map_for, shipped_segmenter

        return estimated_map_for(ep, sim, Path(job.maps_dir), shipped_segmenter())
    map_path = Path(job.maps_dir) / f"v{job.data.scene_version}-{ep.episode_id}.irmap"
    if not map_path.exists():
        map_path.parent.mkdir(parents=True, exist_ok=True)
        with replacing(map_path) as tmp:  # parallel workers never read half a map
            build_route_map(sim, scene, ep, tmp)
    return map_path, ep.goal_object


def run_rollouts(job: RolloutJob) -> dict:
    """Every episode of one scene; writes its labelled visited states to job.shard."""
    from evaluation.episode import run_episode, sim_logic_for
    from evaluation.methods import Method
    from services.sim.episodes import EpisodeError, make_episodes
    from services.sim.traversal import unmapped_goal

    scene, sim, geo = _CACHE.scene(job.seed, job.data.scene_version)
    method = Method("candidate", "network", weights=job.checkpoint, refine=job.refine)
    model = _CACHE.model(job.checkpoint)
    estimated = job.perception == "estimated"
    # estimated maps need a goal the teach run images (the benchmark redraws the others too)
    refuse = unmapped_goal(sim) if estimated else None
    results, parts, errors = [], [], []
    for task, index in job.episodes:
        try:
            ep = make_episodes(job.seed, task, index + 1, geodesic=geo, refuse=refuse)[index]
        except EpisodeError as e:
            errors.append(str(e))
            continue
        map_path, goal = _episode_map(job, sim, scene, ep)
        rec = Recorder(rollout_stack(method, map_path, goal, scene, job.data, model, job))
        logic = sim_logic_for(sim, geo, job.max_steps, rgb=estimated, truth=not estimated)
        res = run_episode(ep, rec, logic, "candidate")
        field_nodes = goal_field(geo, ep.goal_object)
        rows, intents = [], []
        for g, intent, pose in rec.rows[:: job.keep_every]:
            if not 0 < geo.distance_to_object(tuple(pose[:2]), ep.goal_object) < np.inf:
                continue  # inside the goal region (the episode is over) or unreachable
            rows.append((g, expert_labels(geo, field_nodes, pose), pose, "on_policy"))
            intents.append(intent)
        if rows:
            parts.append(pack_rows(rows, job.seed, ep.task, intents))
        results.append(
            {
                "episode_id": ep.episode_id,
                "task": ep.task,
                "success": bool(res.success),
                "steps": res.steps,
                "states": len(rows),
                "wall_s": res.wall_s,
            }
        )
    if parts:
        save_shard(job.shard, concat(parts))
    out = {"seed": job.seed, "episodes": results, "errors": errors, "shard": job.shard}
    # the episodes' outcome beside the shard: a resumed run reports this scene's SR unchanged
    Path(job.shard).parent.mkdir(parents=True, exist_ok=True)
    Path(job.shard).with_suffix(".json").write_text(json.dumps(out))
    return out


def _init_worker() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    torch.set_num_threads(1)  # one thread per worker: 2 workers on 2 cores


def _safe_rollouts(job: RolloutJob) -> dict:
    try:
        return run_rollouts(job)
    except Exception as exc:  # one bad scene must not lose the round: report it by seed
        return {"seed": job.seed, "episodes": [], "errors": [f"{type(exc).__name__}: {exc}"]}


def rollouts(jobs: list[RolloutJob], workers: int, desc: str) -> list[dict]:
    """Run scene jobs (in-process for one worker, else on spawned workers) with a progress bar;
    a job already done (its outcome file exists) is read back instead (reruns resume)."""
    from tqdm import tqdm

    done = [Path(j.shard).with_suffix(".json") for j in jobs]
    todo = [j for j, d in zip(jobs, done, strict=True) if not d.is_file()]
    out: list[dict] = [json.loads(d.read_text()) for d in done if d.is_file()]
    with tqdm(total=len(todo), desc=desc, unit="scene") as bar:
        if workers <= 1 or len(todo) <= 1:
            results = map(_safe_rollouts, todo)
            pool = None
        else:
            # spawn: a fresh interpreter per worker owns its own GL context (fork would share it)
            pool = mp.get_context("spawn").Pool(workers, initializer=_init_worker)
            results = pool.imap_unordered(_safe_rollouts, todo)
        try:
            for r in results:
                out.append(r)
                eps = [e for o in out for e in o["episodes"]]
                bar.set_postfix(sr=f"{np.mean([e['success'] for e in eps]):.2f}" if eps else "-")
                bar.update()
        finally:
            if pool is not None:
                pool.close()
                pool.join()
    return out


def scene_jobs(
    seeds: list[int],
    tasks: tuple[str, ...],
    cfg: DaggerConfig,
    checkpoint: Path,
    shard_of,
    refine: bool = True,
    perception: str = "gt",
    place: str = "gt",
) -> list[RolloutJob]:
    episodes = tuple((t, i) for t in tasks for i in episode_indices(t, cfg.episodes_per_task))
    return [
        RolloutJob(
            seed=s,
            episodes=episodes,
            checkpoint=str(checkpoint),
            refine=refine,
            data=cfg.data,
            max_steps=cfg.max_steps,
            keep_every=cfg.keep_every,
            maps_dir=str(Path(cfg.out_dir) / "maps"),
            shard=str(shard_of(s)),
            perception=perception,
            place=place,
        )
        for s in seeds
    ]


def collect(
    checkpoint: Path,
    seeds: list[int],
    out_dir: Path,
    tasks: tuple[str, ...] = ("imitate", "alt_goal", "shortcut", "reverse"),
    perception: str = "estimated",
    place: str = "gt",
    prefix: str = "est",
    workers: int = 2,
    keep_every: int = 2,
    episodes_per_task: int = 1,
    max_steps: int = 300,
) -> dict:
    """One round of on-policy states outside a DAgger run: `checkpoint` with the safety layer
    on training scenes `seeds`, each visited state labelled by the geodesic expert from the true
    pose, written as `<prefix>-scene<seed>.npz` (+ its outcome .json) under out_dir; a scene
    already done is read back. With estimated perception the controller sees what it sees at
    run time there (the segmenter's maps and masks, the estimated pose's intent)."""
    from shared.conventions import is_eval_seed

    if perception not in ("gt", "estimated"):
        raise ValueError(f"perception={perception!r}: choose gt or estimated")
    if place not in ("gt", "vlad"):
        raise ValueError(f"place={place!r}: choose gt or vlad")
    bad = [s for s in seeds if is_eval_seed(s)]
    if bad:
        raise ValueError(f"seeds {bad[:5]}: rollouts run on training scenes only")
    cfg = replace(
        CONFIGS["full"],
        out_dir=str(out_dir),
        rollout_tasks=tuple(tasks),
        keep_every=keep_every,
        episodes_per_task=episodes_per_task,
        max_steps=max_steps,
        workers=workers,
    )
    out_dir = Path(out_dir)
    jobs = scene_jobs(
        seeds,
        tasks,
        cfg,
        checkpoint,
        lambda s: out_dir / f"{prefix}-scene{s:05d}.npz",
        perception=perception,
        place=place,
    )
    t = time.perf_counter()
    res = summarise(rollouts(jobs, workers, f"rollouts ({perception})"))
    res["seconds"] = time.perf_counter() - t
    res |= {"checkpoint": str(checkpoint), "perception": perception, "place": place}
    res |= {"seeds": seeds, "tasks": list(tasks)}
    (out_dir / f"{prefix}-record.json").write_text(json.dumps(_jsonable(res), indent=1))
    return res


def summarise(results: list[dict]) -> dict:
    eps = [e for r in results for e in r["episodes"]]
    by_task: dict[str, list[bool]] = {}
    for e in eps:
        by_task.setdefault(e["task"], []).append(e["success"])
    return {
        "episodes": len(eps),
        "sr": float(np.mean([e["success"] for e in eps])) if eps else float("nan"),
        "sr_by_task": {t: float(np.mean(v)) for t, v in sorted(by_task.items())},
        "states": int(sum(e["states"] for e in eps)),
        "seconds_per_episode": float(np.mean([e["wall_s"] for e in eps])) if eps else 0.0,
        "errors": [f"{r['seed']}: {m}" for r in results for m in r["errors"]],
    }


# ---------------------------------------------------------------- training


def _load(paths: list[Path]) -> Samples | None:
    parts = [load_shard(p) for p in paths if p.exists()]
    return concat(parts) if parts else None


@torch.no_grad()
def loss_on(checkpoint: Path, s: Samples | None) -> float | None:
    from services.controller.model import load_checkpoint
    from training.train import evaluate

    if s is None or len(s) == 0:
        return None
    return evaluate(load_checkpoint(checkpoint).build(), TensorData(s))


def finetune(
    checkpoint: Path,
    samples: Samples,
    steps: int,
    lr: float,
    tcfg,
    out: Path,
    label: str,
    data: dict | None = None,
    key: str = "dagger",
    record: dict | None = None,
) -> dict:
    """All parameters from `checkpoint` on `samples` (validation split by scene as train.py);
    the checkpoint's metrics gain this stage's under `key`. `data`: the data description to
    save (None: the checkpoint's own), with `record` under `key` when given."""
    from services.controller.model import load_checkpoint, save_checkpoint
    from training.train import split_by_scene, train_stage

    ck = load_checkpoint(checkpoint)
    model = ck.build()
    train_s, val_s = split_by_scene(samples, tcfg.val_fraction)
    gen = torch.Generator().manual_seed(tcfg.seed)
    hist = train_stage(
        model,
        list(model.parameters()),
        TensorData(train_s),
        TensorData(val_s),
        steps,
        lr,
        tcfg,
        gen,
        label,
    )
    metrics = {"val_initial": hist["val"][0], "val_final": hist["val"][-1], "stage": label}
    data = (ck.data if data is None else data) | ({key: record} if record is not None else {})
    save_checkpoint(out, model, data, {**ck.metrics, key: metrics})
    return {**metrics, "seconds": hist["seconds"]}


def plot_record(record: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rounds = record["rounds"]
    r = [e["round"] for e in rounds]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(r, [e["val_sr"] for e in rounds], marker="o", label="IntentReact (DAgger) val SR")
    for name, f in record.get("final", {}).items():
        if f.get("val_sr") is not None:
            ax.plot([r[-1]], [f["val_sr"]], marker="s", ls="", label=f"{name} (same data) val SR")
    ax.set_xlabel("DAgger round (0 = expert data only)")
    ax.set_ylabel("closed-loop success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xticks(r)
    held = [(e["round"], e["heldout_loss"]) for e in rounds if e.get("heldout_loss") is not None]
    if held:
        ax2 = ax.twinx()
        ax2.plot(
            *zip(*held, strict=True),
            color="gray",
            ls="--",
            marker=".",
            label="held-out on-policy MSE",
        )
        ax2.set_ylabel("MSE on val states the previous policy visited")
        ax2.legend(loc="lower right", fontsize=7)
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(f"DAgger on validation scenes {record['config']['val_seeds']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _write(record: dict, out: Path) -> None:
    (out / RECORD_FILE).write_text(json.dumps(record, indent=1))
    plot_record(record, out / PLOT_FILE)


def train_config_of(cfg: DaggerConfig):
    """The training.train config of a DAgger run: round 0 reads the expert shards only."""
    from training import train as tr

    tcfg = tr.get_config(
        cfg.train_config, data_dir=cfg.data_dir, out_dir=str(Path(cfg.out_dir) / "round0")
    )
    return replace(tcfg, data_pattern="scene*.npz")


def run(cfg: DaggerConfig) -> dict:
    """Round 0 (data + staged training when missing), then cfg.rounds DAgger rounds, then the
    baseline and ablations on the final data; returns (and writes) the training record."""
    from services.controller.model import load_checkpoint
    from training import train as tr
    from training.data import generate

    t_start = time.perf_counter()
    out, data_dir = Path(cfg.out_dir), Path(cfg.data_dir)
    out.mkdir(parents=True, exist_ok=True)
    tcfg = train_config_of(cfg)
    torch.set_num_threads(tcfg.threads)
    lr = cfg.finetune_lr if cfg.finetune_lr is not None else tcfg.joint_lr
    record: dict = {"config": _jsonable(asdict(cfg)), "rounds": [], "timings": {}}

    # ---- round 0: expert data and the staged training (skipped when already there)
    t0 = time.perf_counter()
    gen_report = generate(cfg.train_seed_list(), data_dir, cfg.data, cfg.workers)
    record["timings"]["data_s"] = time.perf_counter() - t0
    record["data"] = gen_report
    round0 = Path(cfg.round0_dir) if cfg.round0_dir else out / "round0"
    if not (round0 / tr.WEIGHT_NAMES["film"]).is_file():
        if cfg.round0_dir:
            raise FileNotFoundError(f"{round0} has no {tr.WEIGHT_NAMES['film']}: train it first")
        t0 = time.perf_counter()
        tr.run(tcfg)
        record["timings"]["round0_train_s"] = time.perf_counter() - t0
    expert = load_dir(data_dir, "scene*.npz")
    overlap = sorted(set(map(int, expert.scene_seed)) & set(cfg.val_seed_list()))
    if overlap:
        raise ValueError(f"validation scenes {overlap[:5]} are in the data of {data_dir}")
    _, split_val = tr.split_by_scene(expert, tcfg.val_fraction)
    held_scenes = set(map(int, split_val.scene_seed))  # the loss monitor's scenes: no rollouts
    rollout_pool = [s for s in sorted(set(map(int, expert.scene_seed))) if s not in held_scenes]
    record["loss_monitor_scenes"] = sorted(held_scenes)
    if not rollout_pool:
        raise ValueError(f"seeds {cfg.seeds!r}: no training scene left for rollouts")
    data_desc = {
        "source": str(data_dir),
        "val_scene_seeds": sorted(held_scenes),
        "dagger_val_seeds": cfg.val_seed_list(),
    }

    def validate(r: int, checkpoint: Path, refine: bool = True, tag: str = "") -> dict:
        """Closed-loop SR on the validation scenes; their visited states are kept (held out)."""
        shard_dir = out / "val_onpolicy" / f"{tag}round{r}"
        jobs = scene_jobs(
            cfg.val_seed_list(),
            cfg.val_tasks,
            cfg,
            checkpoint,
            lambda s: shard_dir / f"scene{s:05d}.npz",
            refine,
        )
        t = time.perf_counter()
        res = summarise(rollouts(jobs, cfg.workers, f"val {tag}round {r}"))
        res["seconds"] = time.perf_counter() - t
        return res

    film = round0 / tr.WEIGHT_NAMES["film"]
    v = validate(0, film)
    record["rounds"].append(
        {"round": 0, "checkpoint": str(film), "samples": len(expert), "val_sr": v["sr"], "val": v}
    )
    _write(record, out)
    print(f"dagger round 0: val SR {v['sr']:.3f} over {v['episodes']} episodes", flush=True)

    for r in range(1, cfg.rounds + 1):
        t_round = time.perf_counter()
        seeds = rollout_pool
        if cfg.rollout_scenes is not None and cfg.rollout_scenes < len(rollout_pool):
            start = ((r - 1) * cfg.rollout_scenes) % len(rollout_pool)  # a new slice each round
            seeds = (rollout_pool * 2)[start : start + cfg.rollout_scenes]
        jobs = scene_jobs(
            seeds,
            cfg.rollout_tasks,
            cfg,
            film,
            lambda s, r=r: data_dir / f"dagger{r}-scene{s:05d}.npz",
        )
        t = time.perf_counter()
        roll = summarise(rollouts(jobs, cfg.workers, f"rollouts round {r}"))
        roll["seconds"] = time.perf_counter() - t
        on_policy = [
            data_dir / f"dagger{k}-scene{s:05d}.npz" for k in range(1, r + 1) for s in rollout_pool
        ]
        agg = concat([expert, *([x] if (x := _load(on_policy)) is not None else [])])
        new = out / f"round{r}" / tr.WEIGHT_NAMES["film"]
        ft = finetune(film, agg, cfg.finetune_steps, lr, tcfg, new, f"dagger{r}", data_desc)
        # held out: the states the previous policy visited on the validation scenes
        prev_val = _load(sorted((out / "val_onpolicy" / f"round{r - 1}").glob("*.npz")))
        before, after = loss_on(film, prev_val), loss_on(new, prev_val)
        v = validate(r, new)
        record["rounds"].append(
            {
                "round": r,
                "checkpoint": str(new),
                "samples": len(agg),
                "on_policy_samples": len(agg) - len(expert),
                "rollouts": roll,
                "finetune": ft,
                "heldout_samples": len(prev_val) if prev_val is not None else 0,
                "heldout_loss_before": before,
                "heldout_loss": after,
                "val_sr": v["sr"],
                "val": v,
                "seconds": time.perf_counter() - t_round,
            }
        )
        _write(record, out)
        print(
            f"dagger round {r}: {len(agg)} samples ({roll['states']} new on-policy), "
            f"held-out on-policy MSE {before} -> {after}, val SR {v['sr']:.3f}",
            flush=True,
        )
        film = new

    # ---- the baseline and the ablations on the same final samples, the same steps
    final_dir = out / "final"
    final_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(film, final_dir / tr.WEIGHT_NAMES["film"])
    final_val = _load(sorted((out / "val_onpolicy" / f"round{cfg.rounds}").glob("*.npz")))
    record["final"] = {
        "film": {
            "checkpoint": str(final_dir / tr.WEIGHT_NAMES["film"]),
            "val_sr": record["rounds"][-1]["val_sr"],
            "heldout_loss": loss_on(film, final_val),
            "finetune_steps": cfg.finetune_steps * cfg.rounds,
        }
    }
    variants = cfg.final_variants if cfg.final_variants is not None else ("none", *tcfg.ablations)
    for cond in variants:
        src = round0 / tr.WEIGHT_NAMES[cond]
        if not src.is_file():
            record["final"][cond] = {"skipped": f"{src} missing"}
            continue
        dst = final_dir / tr.WEIGHT_NAMES[cond]
        steps = cfg.finetune_steps * cfg.rounds
        ft = finetune(src, agg, steps, lr, tcfg, dst, f"final-{cond}", data_desc)
        entry = {
            "checkpoint": str(dst),
            "finetune": ft,
            "finetune_steps": steps,
            "heldout_loss": loss_on(dst, final_val),
            "val_sr": None,
        }
        if cond in cfg.final_sr:
            uses_intent = load_checkpoint(dst).config.conditioning != "none"
            # the registry's settings: ObjectReact runs without BEV refinement, variants with
            v = validate(cfg.rounds, dst, refine=uses_intent, tag=f"{cond}-")
            entry["val_sr"], entry["val"] = v["sr"], v
        record["final"][cond] = entry
    record["timings"]["total_s"] = time.perf_counter() - t_start
    _write(record, out)
    return record


def _jsonable(x):
    return json.loads(json.dumps(x, default=str))


def sr_text(record: dict) -> str:
    """One line per round: the numbers a reader checks first."""
    lines = []
    for e in record["rounds"]:
        held = e.get("heldout_loss")
        lines.append(
            f"round {e['round']}: samples {e['samples']}, val SR {e['val_sr']:.3f}"
            + (
                f", held-out on-policy MSE {e['heldout_loss_before']:.4f} -> {held:.4f}"
                if held
                else ""
            )
        )
    for name, f in record.get("final", {}).items():
        if "skipped" in f:
            lines.append(f"final {name}: skipped ({f['skipped']})")
            continue
        sr = f"{f['val_sr']:.3f}" if f.get("val_sr") is not None else "-"
        held = f"{f['heldout_loss']:.4f}" if f.get("heldout_loss") is not None else "-"
        lines.append(f"final {name}: val SR {sr}, held-out on-policy MSE {held}")
    return "\n".join(lines)
