"""`intentreact bench`: methods x tasks x scene seeds on worker processes, each episode in
lock-step through the service logics; one JSON line per finished episode so an interrupted
run resumes where it stopped."""

from __future__ import annotations

import functools
import json
import logging
import multiprocessing as mp
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args

from tqdm import tqdm

from evaluation import methods as method_registry
from evaluation.experiments import Job, realized, run_key
from services.perception.config import GATE, REPROJECT, TRACK, TRACKS
from services.safety.config import (
    BEHIND_WAYPOINT,
    BEHIND_WAYPOINT_DEG_BEFORE,
    ESCAPE_MEMORY_S,
    ESCAPE_TOWARD,
    ESCAPE_WAIT,
    BehindWaypoint,
    EscapeToward,
)
from services.sim.base_error import MAX_SIGMA

log = logging.getLogger("intentreact.bench")


def refinement_defaults(
    perception: str, place: str, scene_version: int = 2
) -> dict[str, str | bool | float]:
    """The refinement settings a run uses unless told: with estimated perception and GT-PR
    the paper's refinement alone (no free-path fallback, a turn toward a waypoint behind), the
    safety layer's defaults else. Chosen on each regime's validation scenes
    (results/validation/README.md). The free-path fallback: with GT-PR SR -3.5 [-9.0, +2.1],
    SPL -1.7 [-6.2, +2.9] over 900-935 (Imitate SR -11.1 [-22.2, -2.8]); VLAD-PR SR +0.0, SPL
    +2.0; GT perception SPL +2.6 [+0.8, +4.4]. The free path toward the intent where the
    waypoint lies behind: GT-PR SR -1.4 [-6.9, +4.9], SPL -0.9 [-5.6, +4.1]; VLAD-PR SR +8.3
    [+1.4, +15.3], SPL +5.1 [+0.1, +10.4]; GT perception SR +6.1 [+4.0, +8.3], SPL +4.8.
    The spin escape's wait for an open view (a fix: the escape gave up facing a wall and came
    back a full turn later facing it again): with GT perception SR +0.1 [-0.3, +0.6], SPL
    +0.1 [-0.2, +0.4] over 940-999 x 3 (2 gained, 1 lost); estimated perception was not run
    with it, so it keeps the escape its tables were made with. The free path toward an
    intent up to 120 deg off straight ahead, not 90: with GT perception SR +2.6 [+1.4, +4.0],
    SPL +2.7 [+1.7, +3.8] over 940-999 x 3, and at 30 deg of intent noise SPL +9.1 [+5.7,
    +12.7]; estimated perception (VLAD-PR at 120: SR +2.1 [-2.8, +6.9], SPL +2.0 [-1.4, +5.7]
    over 900-935) and version-1 scenes keep the 90 their tables were made with. The
    free-path fallback before the side search rather than only where the robot would turn on
    the spot: with GT perception on version-2 scenes SR +1.1 [+0.0, +2.2], SPL +2.2 [+1.2,
    +3.2] over 940-999 x 3, SR +0.0, SPL +1.6 [+0.4, +2.7] over 900-939 x 3; elsewhere it
    was not run, so the fallback stays where it was."""
    from evaluation.stack import behind_waypoint_deg, path_fallback

    gt = perception != "estimated"
    common = {
        "escape_wait": ESCAPE_WAIT and gt,
        "behind_waypoint_deg": behind_waypoint_deg(gt, scene_version),
    }
    if (perception, place) == ("estimated", "gt"):
        return {"path_fallback": "off", "behind_waypoint": "rotate", **common}
    return {
        "path_fallback": path_fallback(gt, scene_version),
        "behind_waypoint": BEHIND_WAYPOINT,
        **common,
    }


@dataclass(frozen=True)
class BenchOptions:
    out_dir: Path
    workers: int = 2
    max_steps: int = 300
    trajectories: bool = False  # write a top-down PNG per episode
    cache_dir: Path | None = None  # teach-run maps; default out_dir/maps
    distributed: bool = False  # through the real services over Zenoh instead of in-process
    scene_version: int = 1  # procedural generator (1: the committed benchmark's scenes)
    localize: str | None = None  # GT localiser; None: "pose" on version 1, "position" after
    perception: str = "gt"  # "estimated": frames without truth, maps by the segmenter
    place: str = "gt"  # estimated perception's localiser: "gt" (GT-PR) | "vlad" (VLAD-PR)
    # estimated maps' mask association: "features" (RootSIFT; rows lack it) | "depth" |
    # "truth" (the teach images' true ids: a bound, like GT-PR)
    association: str = "features"
    # estimated maps from teach runs that also look back from every frame (a rear camera)
    back_views: bool = False
    # VLAD-PR's position between PnP fixes: "odometry" (rows say so) or "off" (rows lack it)
    track: str = TRACK
    # VLAD-PR tracked: masks no feature matched take the map objects projected into them
    # from the tracked pose ("reproject": true in rows; rows made without it lack it)
    reproject: bool = REPROJECT
    # VLAD-PR tracked: a fix that jumps from the carried pose waits for others to confirm it
    # ("gate": true in rows; rows made without it lack it)
    gate: bool = GATE
    # the refinement's free-path fallback (methods that refine); "off": the paper's alone;
    # None: the perception regime's own (`refinement_defaults`)
    path_fallback: str | None = None
    # the refinement with nothing free in any direction: "stop" (rows lack it) or "turn"
    trapped: str = "stop"
    # a waypoint behind the robot with the intent ahead: "path" (the free path toward the
    # intent; rows say so) or "rotate" (on the spot toward the waypoint; rows lack it);
    # None: the perception regime's own (`refinement_defaults`)
    behind_waypoint: str | None = None
    # how far off straight ahead that intent may lie (degrees); rows of 90 lack it; None: the
    # perception regime's own (`refinement_defaults`)
    behind_waypoint_deg: float | None = None
    escape: bool = True  # the safety layer's spin escape; rows made without it lack "escape"
    # where the escape heads; rows of the most open direction (the first escape) lack it
    escape_toward: str = ESCAPE_TOWARD
    # how long the path escape remembers seen floor; rows made without the memory lack it
    escape_memory_s: float = ESCAPE_MEMORY_S
    # an escape with nothing open in view waits for an open direction (rows say so) or
    # gives up until the next full turn (rows lack it); None: the perception regime's own
    # (`refinement_defaults`)
    escape_wait: bool | None = None
    # the networks' weights from here (same file names); None: the shipped weights/v<N>/
    weights_dir: Path | None = None
    # how far the simulated base strays from its commands (relative sigma; rows of 0 lack it)
    base_error: float = 0.0
    # the error of the odometry the simulated base publishes (relative sigma); None: it
    # publishes none, and what carries a pose integrates the commands (rows lack it)
    odometry: float | None = None
    # 0: the episodes as drawn; k >= 1: realisation k, every start heading turned by a tiny
    # angle drawn per episode (`experiments.realized`; rows of 0 lack it)
    realization: int = 0

    def __post_init__(self) -> None:
        regime = refinement_defaults(self.perception, self.place, self.scene_version)
        for field_name, value in regime.items():
            if getattr(self, field_name) is None:
                object.__setattr__(self, field_name, value)
        if self.path_fallback not in ("off", "stuck", "blocked"):
            raise ValueError(f"path_fallback={self.path_fallback!r}: choose off, stuck or blocked")
        if self.behind_waypoint not in get_args(BehindWaypoint):
            raise ValueError(
                f"behind_waypoint={self.behind_waypoint!r}: choose "
                + ", ".join(get_args(BehindWaypoint))
            )
        if not 0.0 <= self.behind_waypoint_deg <= 180.0:
            raise ValueError(
                f"behind_waypoint_deg={self.behind_waypoint_deg!r}: must lie in [0, 180] degrees"
            )
        if self.trapped not in ("stop", "turn"):
            raise ValueError(f"trapped={self.trapped!r}: choose stop or turn")
        if self.escape_toward not in get_args(EscapeToward):
            raise ValueError(
                f"escape_toward={self.escape_toward!r}: choose " + ", ".join(get_args(EscapeToward))
            )
        if self.perception not in ("gt", "estimated"):
            raise ValueError(f"perception={self.perception!r}: choose gt or estimated")
        if self.place not in ("gt", "vlad"):
            raise ValueError(f"place={self.place!r}: choose gt or vlad")
        if self.back_views and self.perception != "estimated":
            raise ValueError("back_views: the estimated maps' teach runs only (perception gt)")
        if self.track not in TRACKS:
            raise ValueError(f"track={self.track!r}: choose one of {', '.join(TRACKS)}")
        if self.association not in ("features", "depth", "truth"):
            raise ValueError(f"association={self.association!r}: choose features, depth or truth")
        if self.perception == "estimated" and (self.distributed or self.scene_version < 2):
            raise ValueError(
                "estimated perception runs in-process on version-2 (textured) scenes only"
            )
        if self.localize not in (None, "position", "pose", "shared"):
            raise ValueError(f"localize={self.localize!r}: choose position, pose or shared")
        if self.scene_version not in (1, 2):
            raise ValueError(f"scene_version={self.scene_version!r}: choose 1 or 2")
        if not self.escape_memory_s >= 0:
            raise ValueError(f"escape_memory_s={self.escape_memory_s!r}: must be >= 0 seconds")
        if not 0.0 <= self.base_error <= MAX_SIGMA:
            raise ValueError(
                f"base_error={self.base_error!r}: a relative sigma in [0, {MAX_SIGMA}]"
            )
        if self.odometry is not None and not 0.0 <= self.odometry <= MAX_SIGMA:
            raise ValueError(f"odometry={self.odometry!r}: a relative sigma in [0, {MAX_SIGMA}]")
        if not (isinstance(self.realization, int) and self.realization >= 0):
            raise ValueError(f"realization={self.realization!r}: 0 (the episodes) or a draw k >= 1")
        if self.weights_dir is not None and not Path(self.weights_dir).is_dir():
            raise ValueError(f"weights_dir={str(self.weights_dir)!r}: no such directory")

    @property
    def tracking(self) -> bool:
        """Whether estimated perception carries its own pose: VLAD-PR tracked."""
        return self.perception == "estimated" and self.place == "vlad" and self.track != "off"

    @property
    def reprojecting(self) -> bool:
        """Whether estimated perception projects map nodes: VLAD-PR tracked only."""
        return self.reproject and self.tracking

    @property
    def gating(self) -> bool:
        """Whether estimated perception gates its fixes: VLAD-PR tracked only."""
        return self.gate and self.tracking

    def weights(self, method: method_registry.Method) -> Path | None:
        """The weights file `method` runs in this benchmark (None: it has none)."""
        if method.weights is None:
            return None
        if self.weights_dir is not None:
            return Path(self.weights_dir) / method.weights
        return method.weights_for(self.scene_version)

    @property
    def localizer(self) -> str:
        from evaluation.stack import default_localizer

        return self.localize if self.localize is not None else default_localizer(self.scene_version)


class _Worker:
    """Per-process caches: one scene (simulator + geodesic + episodes) and loaded models."""

    def __init__(self, scene_version: int = 1) -> None:
        self.version = scene_version  # of the scenes asked for; set per job by run_job
        self.loaded: tuple[int, int] | None = None  # (seed, version) of the cached scene
        self.models: dict[Path, object] = {}

    def scene(self, seed: int):
        from services.sim.geodesic import Geodesic
        from services.sim.scene import generate_scene
        from services.sim.world import Simulator

        if self.loaded != (seed, self.version):
            if self.loaded is not None:
                self.sim.close()
            self.loaded = (seed, self.version)
            self.scene_obj = generate_scene(seed, self.version)
            self.sim = Simulator(self.scene_obj)
            self.geo = Geodesic(self.scene_obj)
            self.episodes: dict[tuple[str, int], object] = {}
        return self.sim, self.geo

    def episode(self, seed: int, task: str, index: int):
        from services.sim.episodes import make_episodes
        from services.sim.traversal import unmapped_goal

        self.scene(seed)
        key = (task, index)
        if key not in self.episodes:
            # from version 2 on, an episode whose goal the teach run cannot image is redrawn
            # (version 1 keeps the committed benchmark's episodes)
            refuse = unmapped_goal(self.sim) if self.version >= 2 else None
            self.episodes[key] = make_episodes(
                seed, task, index + 1, geodesic=self.geo, refuse=refuse
            )[index]
        return self.episodes[key]

    def model(self, path: Path):
        from services.controller.model import load_checkpoint

        if path not in self.models:
            self.models[path] = load_checkpoint(path).build().eval()
        return self.models[path]


_W: _Worker | None = None


def _init_worker() -> None:
    global _W
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(1)
    logging.basicConfig(level=logging.WARNING)
    _W = _Worker()


def run_job(job: Job, opts: BenchOptions) -> dict:
    """One episode; returns its result row (or an error row saying why it could not run)."""
    return traced_job(job, opts)[0]


def traced_job(job: Job, opts: BenchOptions, record: bool = False) -> tuple[dict, Any]:
    """`run_job`'s row and the episode's `EpisodeResult`, with its trajectory step by step
    when `record` (or `opts.trajectories`); None beside an error row. Runs in the calling
    process's worker (`_W`), whose `scene_obj` is then the episode's scene."""
    from evaluation.episode import run_episode, sim_logic_for
    from evaluation.stack import StackOptions, build_stack, map_for
    from services.sim.episodes import EpisodeError

    w = _W or _Worker()
    w.version = opts.scene_version
    method = method_registry.get(job.method)
    try:
        base = w.episode(job.scene_seed, job.task, job.index)
    except EpisodeError as e:
        return {
            "key": job.key,
            "error": str(e),
            "experiment": job.experiment,
            "method": job.method,
            "scene_seed": job.scene_seed,
            "task": job.task,
            **_regime(opts, method),
        }, None
    sim, geo = w.scene(job.scene_seed)
    # the realisation turns the episode before its variant, so what shares a run still does
    base = realized(base, opts.realization)
    ep, bias = job.variant(base)
    cache = opts.cache_dir or opts.out_dir / "maps"
    goal = base.goal_object
    if opts.perception == "estimated":
        from evaluation.estimated_map import estimated_map_for, shipped_segmenter

        map_path, goal = estimated_map_for(
            base, sim, cache, shipped_segmenter(), opts.association, opts.back_views
        )
    else:
        map_path = map_for(base, sim, cache)
    weights = opts.weights(method)
    stack_opts = StackOptions(
        intent_bias_deg=bias,
        structure_ids=tuple(w.scene_obj.structure_ids),
        localize=opts.localizer,
        scene_version=opts.scene_version,
        perception=opts.perception,
        place=opts.place,
        track=opts.track,
        reproject=opts.reprojecting,
        gate=opts.gating,
        path_fallback=opts.path_fallback,
        trapped=opts.trapped,
        behind_waypoint=opts.behind_waypoint,
        behind_waypoint_deg=opts.behind_waypoint_deg,
        escape=opts.escape,
        escape_toward=opts.escape_toward,
        escape_memory_s=opts.escape_memory_s,
        escape_wait=opts.escape_wait,
        weights=weights,
    )
    if opts.distributed:
        from evaluation.distributed import run_distributed

        res = run_distributed(
            job,
            ep,
            base,
            map_path,
            stack_opts,
            opts.max_steps,
            opts.out_dir / "logs",
            scene_version=opts.scene_version,
            goal_object=goal,
            base_error=opts.base_error,
            odometry=opts.odometry,
        )
    else:
        stack = build_stack(
            method,
            map_path,
            goal,
            stack_opts,
            model=w.model(weights) if weights else None,
            controller=(
                method_registry.ExpertController(geo, base.goal_object)
                if method.controller == "expert"
                else None
            ),
        )
        res = run_episode(
            ep,
            stack,
            sim_logic_for(
                sim,
                geo,
                opts.max_steps,
                rgb=opts.perception == "estimated",
                truth=opts.perception == "gt",
                base_error=opts.base_error,
                odometry=opts.odometry,
            ),
            method.name,
            job.experiment,
            intent_bias_deg=bias,
            record=record or opts.trajectories,
        )
    if opts.trajectories:
        from evaluation.trajectory_plot import plot_trajectory

        out = _trajectory_png(opts, job.key)
        out.parent.mkdir(parents=True, exist_ok=True)
        plot_trajectory(w.scene_obj, ep, res, out)
    row = {"key": job.key, **res.row(), "noise_deg": job.noise_deg, **_regime(opts, method)}
    if "scene_version" in row and weights is not None:
        row["weights"] = _weights_name(weights)
    return row, res


def _weights_name(path: Path) -> str:
    """A row's weights: relative to the repository for the shipped ones, else as given."""
    try:
        return str(path.resolve().relative_to(method_registry.WEIGHTS.parent.resolve()))
    except ValueError:
        return str(path)


def _regime(opts: BenchOptions, method: method_registry.Method) -> dict:
    """The settings a row was made under, as `done_keys` compares them; error rows carry them
    too, so a resumed run judges them like the others."""
    return _episode_regime(opts) | _method_regime(opts, method)


def _episode_regime(opts: BenchOptions) -> dict:
    """The settings every row of a run carries whatever its method (`_REGIME_FIELDS`), each
    only where it is not the value rows made before it existed read as."""
    out: dict = {}
    if opts.scene_version != 1 or opts.localizer != "pose":  # rows of the first regime lack them
        out |= {"scene_version": opts.scene_version, "localize": opts.localizer}
    if opts.perception != "gt":
        out |= {"perception": opts.perception, "place": opts.place}
        if opts.association != "features":
            out["association"] = opts.association
        if opts.back_views:
            out["back_views"] = True
        if opts.place == "vlad" and opts.track != "off":
            out["track"] = opts.track
        if opts.reprojecting:
            out["reproject"] = True
        if opts.gating:
            out["gate"] = True
    if opts.base_error > 0:
        out["base_error"] = opts.base_error
    if opts.odometry is not None:
        out["odometry"] = opts.odometry
    if opts.realization:
        out["realization"] = opts.realization
    return out


def _method_regime(opts: BenchOptions, method: method_registry.Method) -> dict:
    """The settings of `method`'s rows beyond the episode's: refinement and environment."""
    out: dict = {}
    if method.refine and opts.path_fallback != "off":
        out["path_fallback"] = opts.path_fallback
    if method.refine and opts.trapped != "stop":
        out["trapped"] = opts.trapped
    if method.refine and method.intent and opts.behind_waypoint != "rotate":
        out["behind_waypoint"] = opts.behind_waypoint
        if opts.behind_waypoint_deg != BEHIND_WAYPOINT_DEG_BEFORE:  # behind_waypoint is "path"
            out["behind_waypoint_deg"] = opts.behind_waypoint_deg
    if method.refine and opts.escape:
        out["escape"] = True
        if opts.escape_toward != "open":
            out["escape_toward"] = opts.escape_toward
        if opts.escape_toward == "path" and opts.escape_memory_s > 0:
            out["escape_memory_s"] = opts.escape_memory_s
        if opts.escape_wait:
            out["escape_wait"] = True
    if env := _environment(opts, method):
        out["env"] = env
    return out


def _environment(opts: BenchOptions, method: method_registry.Method) -> dict[str, str]:
    """The service settings this process's environment changes for `method`'s episodes
    (`evaluation.stack.environment_overrides`): once per method, perception and `IR_*`
    environment, not once per row of a resumed file."""
    ir = tuple(sorted((k, v) for k, v in os.environ.items() if k.upper().startswith("IR_")))
    return dict(_environment_of(method.name, opts.perception, ir))


@functools.lru_cache(maxsize=64)
def _environment_of(method: str, perception: str, _ir: tuple) -> tuple[tuple[str, str], ...]:
    from evaluation.stack import StackOptions, environment_overrides

    found = environment_overrides(method_registry.get(method), StackOptions(perception=perception))
    return tuple(found.items())


def environment_notes(jobs: list[Job], opts: BenchOptions) -> list[str]:
    """What to tell the user before a run: each environment variable that changes its
    episodes (recorded in their rows as `env`), and each `IR_<SERVICE>_*` variable that
    names no setting (ignored)."""
    from evaluation.stack import SERVICE_CONFIGS
    from shared.service import unknown_env_warnings

    changed: dict[str, str] = {}
    for name in sorted({j.method for j in jobs}):
        changed |= _environment(opts, method_registry.get(name))
    notes = [
        f"bench: {k}={v} from the environment changes every episode it reaches (rows: env)"
        for k, v in changed.items()
    ]
    for service, cls in SERVICE_CONFIGS.items():
        notes += [f"bench: {w}" for w in unknown_env_warnings(cls, service)]
    return notes


def _run_job_star(args: tuple[Job, BenchOptions]) -> dict:
    return run_job(*args)


# The settings a results file must share with the run that resumes it (`_episode_regime`
# writes them on every row): what a user reads, the row's field, and its value in rows that
# lack it (made before the field existed, or at the default).
_REGIME_FIELDS: tuple[tuple[str, str, object], ...] = (
    ("scene version", "scene_version", 1),
    ("localiser", "localize", "pose"),
    ("perception", "perception", "gt"),
    ("place", "place", "gt"),
    ("association", "association", "features"),
    ("back views", "back_views", False),
    ("track", "track", "off"),
    ("base error", "base_error", 0.0),
    ("reproject", "reproject", False),
    ("gate", "gate", False),
    ("odometry", "odometry", None),
    ("realization", "realization", 0),
)


def done_keys(results: Path, opts: BenchOptions | None = None) -> set[str]:
    """Keys already in `results`; refuses a file made under another regime (scene version,
    localiser, perception, ...: `_REGIME_FIELDS`), since resuming would mix two in one table,
    naming each setting that differs."""
    if not results.exists():
        return set()
    ours = _episode_regime(opts) if opts is not None else {}
    keys = set()
    for line in results.read_text().splitlines():
        try:
            row = json.loads(line)
            keys.add(row["key"])
        except (json.JSONDecodeError, KeyError, TypeError):
            continue  # a line cut by an interrupted write: that job runs again
        if opts is not None:
            differ = [
                f"{label} {row.get(field, default)} (this run: {ours.get(field, default)})"
                for label, field, default in _REGIME_FIELDS
                if row.get(field, default) != ours.get(field, default)
            ]
            _same_environment(results, row, opts)
            if differ:
                raise SystemExit(
                    f"{results} holds rows made under other settings: {', '.join(differ)}; "
                    "use another --out"
                )
            _same_refinement(results, row, opts)
    return keys


def _same_environment(results: Path, row: dict, opts: BenchOptions) -> None:
    """A row's environment overrides (`env`, none when absent) must be this run's."""
    try:
        method = method_registry.get(row.get("method", ""))
    except ValueError:
        return  # an error row, or a method this version no longer has
    theirs, ours = row.get("env", {}), _environment(opts, method)
    if theirs != ours:

        def say(env: dict) -> str:
            return " ".join(f"{k}={v}" for k, v in sorted(env.items())) or "none"

        raise SystemExit(
            f"{results} holds {row['method']} rows made with the environment settings "
            f"{say(theirs)}; this run's are {say(ours)}: use another --out (or set them alike)"
        )


# The refinement settings a method's rows must share with the run that resumes them, as
# `_method_regime` writes them (a method that does not refine names none; the spin escape's
# heading and memory only where it escapes): what a user reads, the row's field, its value in
# rows that lack it (made before it existed, or at the value that is not written), the option.
_REFINE_FIELDS: tuple[tuple[str, str, object, str], ...] = (
    ("path fallback", "path_fallback", "off", "--path-fallback"),
    ("trapped", "trapped", "stop", "--trapped"),
    ("behind waypoint", "behind_waypoint", "rotate", "--behind-waypoint"),
    (
        "behind waypoint's intent range",
        "behind_waypoint_deg",
        BEHIND_WAYPOINT_DEG_BEFORE,
        "--behind-waypoint-deg",
    ),
    ("spin escape", "escape", False, "--escape"),
    ("escape heading", "escape_toward", "open", "--escape-toward"),
    ("escape memory", "escape_memory_s", 0.0, "--escape-memory"),
    ("escape's wait for an open view", "escape_wait", False, "--escape-wait"),
)


def _same_refinement(results: Path, row: dict, opts: BenchOptions) -> None:
    """A row's refinement settings (`_REFINE_FIELDS`) and weights must be this run's."""
    try:
        method = method_registry.get(row.get("method", ""))
    except ValueError:
        return  # an error row, or a method this version no longer has

    def made(label: str, value: object) -> str:
        if isinstance(value, bool):
            return f"{'with' if value else 'without'} the {label}"
        return f"with {label} {value!r}"

    ours = _method_regime(opts, method)
    for label, field, default, option in _REFINE_FIELDS:
        theirs, mine = row.get(field, default), ours.get(field, default)
        if theirs != mine:
            hint = (
                (option if theirs else f"--no-{option[2:]}")
                if isinstance(theirs, bool)
                else f"{option} {theirs}"
            )
            raise SystemExit(
                f"{results} holds {row['method']} rows made {made(label, theirs)}, this run "
                f"{made(label, mine)}: use another --out (or {hint})"
            )
    mine_w, theirs_w = opts.weights(method), row.get("weights")
    if theirs_w is not None and mine_w is not None and theirs_w != _weights_name(mine_w):
        raise SystemExit(
            f"{results} holds {row['method']} rows of the weights {theirs_w}; this run's are "
            f"{_weights_name(mine_w)}: use another --out"
        )


def check_runnable(jobs: list[Job], opts: BenchOptions) -> None:
    """ValueError naming the methods `opts` cannot run: the geodesic-expert bound reads the
    simulator's geodesic and the true pose, so it runs in-process with GT perception only."""
    expert = sorted(
        {j.method for j in jobs if method_registry.get(j.method).controller == "expert"}
    )
    if expert and (opts.distributed or opts.perception != "gt"):
        raise ValueError(
            f"methods {expert} (the geodesic-expert bound) run in-process with GT perception "
            "only: they read the simulator's geodesic and the true pose"
        )


def run_bench(jobs: list[Job], opts: BenchOptions) -> Path:
    """Run every job not yet in out_dir/results.jsonl; returns that file. Jobs that share a
    run key (`Job.run_key`) run once and each gets its own row; in-process only, where a run
    is deterministic (distributed runs are timed by the wall clock, so each runs)."""
    check_runnable(jobs, opts)
    for note in environment_notes(jobs, opts):
        print(note)
    opts.out_dir.mkdir(parents=True, exist_ok=True)
    results = opts.out_dir / "results.jsonl"
    done = done_keys(results, opts)
    todo = sorted((j for j in jobs if j.key not in done), key=lambda j: (j.scene_seed, j.task))
    if done:
        print(
            f"bench: resuming, {len(jobs) - len(todo)} of {len(jobs)} episodes already in {results}"
        )
    # distributed runs are timed by the wall clock: each job is its own group there
    group = (lambda key: key) if opts.distributed else run_key
    made = {} if opts.distributed else _rows_by_run(results)
    waiting: dict[str, list[Job]] = {}  # group -> the jobs its row answers
    runs: list[Job] = []
    for j in todo:
        g = group(j.key)
        if g not in waiting and g not in made:
            runs.append(j)
        waiting.setdefault(g, []).append(j)
    t0 = time.time()
    with open(results, "a") as f, tqdm(total=len(todo), desc="episodes", unit="ep") as bar:

        def write(row: dict) -> None:
            f.write(json.dumps(row) + "\n")
            f.flush()
            bar.update(1)
            if "error" in row:
                bar.write(f"bench: {row['key']} skipped: {row['error']}")

        def answer(row: dict) -> None:
            """`row` for its own job and as each twin's row."""
            for job in waiting.pop(group(row["key"]), []):
                if job.key == row["key"]:
                    write(row)
                else:
                    write(job.relabel(row))
                    _copy_trajectory(opts, row["key"], job.key)

        for row in made.values():  # resumed: rows already made answer their new twins
            answer(row)
        if opts.workers <= 1:
            _init_worker()
            for j in runs:
                answer(run_job(j, opts))
        else:
            ctx = mp.get_context("spawn")  # no GL context or torch threads inherited by fork
            with ctx.Pool(opts.workers, initializer=_init_worker) as pool:
                for row in pool.imap_unordered(_run_job_star, [(j, opts) for j in runs]):
                    answer(row)
    print(
        f"bench: {len(todo)} episodes ({len(runs)} run, the others repeat one of them) in "
        f"{time.time() - t0:.0f} s -> {results}"
    )
    return results


def map_traced(fn: Any, work: list, workers: int, path: Path, desc: str) -> list[dict]:
    """`fn` over `work` in `workers` benchmark worker processes (the `traced_job` diagnostics
    of `bench/`), each result written to `path` as a JSON line as it comes; returns them."""
    out: list[dict] = []
    with (
        mp.get_context("spawn").Pool(workers, initializer=_init_worker) as pool,
        open(path, "w") as f,
    ):
        for r in tqdm(pool.imap_unordered(fn, work), total=len(work), desc=desc):
            f.write(json.dumps(r) + "\n")
            out.append(r)
    return out


def _rows_by_run(results: Path) -> dict[str, dict]:
    """The rows already in `results` by run key (the first of each)."""
    out: dict[str, dict] = {}
    if not results.exists():
        return out
    for line in results.read_text().splitlines():
        try:
            row = json.loads(line)
            out.setdefault(run_key(row["key"]), row)
        except (json.JSONDecodeError, KeyError, TypeError, AttributeError, IndexError):
            continue
    return out


def _trajectory_png(opts: BenchOptions, key: str) -> Path:
    return opts.out_dir / "trajectories" / f"{key.replace('|', '_')}.png"


def _copy_trajectory(opts: BenchOptions, source_key: str, key: str) -> None:
    """A repeated run's top-down picture under the repeating job's name too."""
    src = _trajectory_png(opts, source_key)
    if opts.trajectories and src.exists():
        shutil.copyfile(src, _trajectory_png(opts, key))
