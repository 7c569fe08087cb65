"""The four services' logic for one method and one episode, wired in-process exactly as the
bus wires them, and the teach-run map each episode navigates by (built once, cached)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from evaluation.methods import Method
from services.controller.config import ControllerConfig
from services.controller.logic import ControllerLogic
from services.perception.__main__ import logic_for
from services.perception.config import GATE, REPROJECT, TRACK, PerceptionConfig
from services.planner.builder import build_map
from services.planner.config import PlannerConfig
from services.planner.logic import PlannerLogic
from services.safety.config import (
    BEHIND_WAYPOINT,
    BEHIND_WAYPOINT_DEG,
    BEHIND_WAYPOINT_DEG_BEFORE,
    ESCAPE_MEMORY_S,
    ESCAPE_TOWARD,
    ESCAPE_TURNS,
    ESCAPE_WAIT,
    PATH_FALLBACK,
    PATH_FALLBACK_BEFORE,
    SafetyConfig,
)
from services.safety.logic import SafetyLogic
from services.sim.episodes import Episode
from services.sim.traversal import render_traversal
from services.sim.world import Simulator
from shared.conventions import MAP_SUFFIX, STRUCTURE_IDS
from shared.inproc import InProcess
from shared.mapfile import replacing, save_map
from shared.service import ServiceConfig, env_overrides


@dataclass(frozen=True)
class StackOptions:
    intent_bias_deg: float = 0.0  # paper §IV-D intent noise: constant bias per episode
    threads: int = 1  # torch threads per worker (2 workers on 2 cores)
    structure_ids: tuple[int, ...] = STRUCTURE_IDS  # the scene's non-object ids (its version's)
    localize: str = "pose"  # perception's GT localiser: "position" (GT-PR) | "pose" | "shared"
    scene_version: int = 1  # the scenes' generator version: picks the weights trained on them
    perception: str = "gt"  # "estimated": RGB + depth only, the learned-perception pipeline
    place: str = "gt"  # estimated perception's localiser: "gt" (GT-PR) or "vlad" (VLAD-PR)
    track: str = TRACK  # VLAD-PR's position between PnP fixes: "odometry" or "off"
    reproject: bool = REPROJECT  # VLAD-PR tracked: unmatched masks take projected map objects
    gate: bool = GATE  # VLAD-PR tracked: a fix that jumps waits for others to confirm it
    # the refinement's free-path fallback (methods that refine): "off" = the paper's alone;
    # None: `path_fallback(perception == "gt", scene_version)`
    path_fallback: str | None = None
    trapped: str = "stop"  # the refinement with nothing free anywhere: stop or turn
    behind_waypoint: str = BEHIND_WAYPOINT  # a waypoint behind, intent ahead: path | rotate
    # "ahead": within +-this of straight on; None: `behind_waypoint_deg(True, scene_version)`
    behind_waypoint_deg: float | None = None
    escape: bool = True  # the safety layer's spin escape (methods that refine)
    escape_toward: str = ESCAPE_TOWARD  # where it heads: open | intent | path
    escape_memory_s: float = ESCAPE_MEMORY_S  # the path escape's floor memory (0: none)
    escape_wait: bool = ESCAPE_WAIT  # an escape with nothing open in view waits for an open one
    weights: Path | None = None  # the network's weights file; None: the method's shipped ones


def behind_waypoint_deg(gt_perception: bool, scene_version: int) -> float:
    """The range of the free path toward the intent behind a waypoint a lock-step run uses
    unless told: the safety layer's default where it was chosen (GT perception, version-2
    scenes), the range before it elsewhere (version-1 scenes: 6 of 9 Opposite-180 episodes of
    170-178 against 7 at 90; estimated perception with VLAD-PR: SR +2.1 [-2.8, +6.9], SPL +2.0
    [-1.4, +5.7] over 900-935, no interval excluding 0)."""
    return (
        BEHIND_WAYPOINT_DEG
        if _chosen_here(gt_perception, scene_version)
        else BEHIND_WAYPOINT_DEG_BEFORE
    )


def path_fallback(gt_perception: bool, scene_version: int) -> str:
    """The refinement's free-path fallback a lock-step run uses unless told: the safety
    layer's default where it was chosen (before the side search; GT perception, version-2
    scenes), the one before it elsewhere (only where the robot would turn on the spot: the
    version-1 tables and the estimated-perception VLAD-PR row were made with it)."""
    return PATH_FALLBACK if _chosen_here(gt_perception, scene_version) else PATH_FALLBACK_BEFORE


def _chosen_here(gt_perception: bool, scene_version: int) -> bool:
    """Whether a run is in the regime the safety layer's newer defaults were chosen in (GT
    perception, version-2 scenes); elsewhere a lock-step run keeps the settings before them."""
    return gt_perception and scene_version >= 2


def default_localizer(scene_version: int) -> str:
    """GT perception's localiser unless told: the heading-weighted one the version-1 tables
    were made with, the paper's position-only GT-PR on every later generator's scenes."""
    return "pose" if scene_version == 1 else "position"


def map_for(ep: Episode, sim: Simulator, cache_dir: Path) -> Path:
    """The episode's teach-run map, built from a rendered traversal on first use; the scene's
    structure ids (its generator version's) are culled from the graph."""
    version = sim.scene.version
    tag = "" if version == 1 else f"v{version}-"  # version 1 names: the committed cache
    path = cache_dir / f"{tag}{ep.scene_seed}-{ep.task}-{ep.index}{MAP_SUFFIX}"
    if not path.exists():
        cache_dir.mkdir(parents=True, exist_ok=True)
        trav = render_traversal(sim, ep.teach_route, look_at=ep.goal_xy, look_object=ep.goal_object)
        topo = build_map(
            trav, source=f"episode {ep.episode_id}", structure_ids=sim.scene.structure_ids
        )
        with replacing(path) as tmp:  # parallel workers never read half a map
            save_map(topo, tmp)
    return path


def imitate_map(seed: int, cache_dir: Path, version: int = 1) -> tuple[Episode, Path]:
    """Scene `seed`'s first imitate episode and its teach-run map (built on first use), in
    the scenes of generator `version`."""
    from services.sim.episodes import make_episodes
    from services.sim.geodesic import Geodesic
    from services.sim.scene import generate_scene

    scene = generate_scene(seed, version)
    sim = Simulator(scene)
    try:
        ep = make_episodes(seed, "imitate", 1, geodesic=Geodesic(scene))[0]
        return ep, map_for(ep, sim, cache_dir)
    finally:
        sim.close()


# the services of a stack and their config classes
SERVICE_CONFIGS: dict[str, type[ServiceConfig]] = {
    "perception": PerceptionConfig,
    "planner": PlannerConfig,
    "controller": ControllerConfig,
    "safety": SafetyConfig,
}


def service_settings(
    method: Method, map_path: Path, goal_object: int, opts: StackOptions, lockstep: bool = True
) -> dict[str, tuple[type[ServiceConfig], dict]]:
    """Each service's config class and the fields this run sets itself; every other field
    comes from the environment (`IR_<SERVICE>_*`) or the class's default."""
    # lock-step frames carry simulated time: no wall-clock staleness; and the world waits for
    # the command, so a slow step is never a lost input
    common = {"max_age_s": 0.0} if lockstep else {}
    # nor intents held by wall-clock lifetimes: a frame without a valid intent gets none
    hold = {"hold_planner_intent": not lockstep}
    timeouts = {"depth_timeout_s": 30.0, "waypoint_timeout_s": 30.0} if lockstep else {}
    estimated = opts.perception == "estimated"
    # frames without truth carry no pose: the safety layer's memory follows odometry
    pose_source = {"pose_source": "odometry"} if estimated else {}
    perception = {
        "mode": "estimated" if estimated else "gt",
        "place": opts.place if estimated else "vlad",
        "map_path": str(map_path),
        "structure_ids": list(opts.structure_ids),
        "localize": opts.localize,
        "track": opts.track,
        "reproject": opts.reproject,
        "gate": opts.gate,
    }
    planner = {
        "map_path": str(map_path),
        "goal_object": goal_object,
        "intent_bias_deg": opts.intent_bias_deg,
    }
    controller = {
        # the expert bound's controller is built by the caller; its config is the default's
        "method": "network" if method.controller == "expert" else method.controller,
        "weights": _weights(method, opts),
        "threads": opts.threads,
    }
    safety = {
        "refine": method.refine,
        # lock-step episodes of a method that does not refine read no grid (no operator
        # drives, nobody watches the published one): not built, the same commands
        "build_bev": method.refine or not lockstep,
        "path_fallback": (
            path_fallback(not estimated, opts.scene_version)
            if opts.path_fallback is None
            else opts.path_fallback
        ),
        "trapped": opts.trapped,
        "behind_waypoint": opts.behind_waypoint,
        "behind_waypoint_deg": (
            behind_waypoint_deg(not estimated, opts.scene_version)
            if opts.behind_waypoint_deg is None
            else opts.behind_waypoint_deg
        ),
        "escape_turns": ESCAPE_TURNS if opts.escape else 0.0,
        "escape_toward": opts.escape_toward,
        "escape_memory_s": opts.escape_memory_s,
        "escape_wait": opts.escape_wait,
    }
    fields = {
        "perception": perception | common,
        "planner": planner | common,
        "controller": controller | hold | common,
        "safety": safety | timeouts | pose_source | common,
    }
    return {name: (SERVICE_CONFIGS[name], fields[name]) for name in SERVICE_CONFIGS}


def service_configs(
    method: Method, map_path: Path, goal_object: int, opts: StackOptions, lockstep: bool = True
) -> dict[str, ServiceConfig]:
    """The typed configs the services read from their environment for this run (the sim's
    is the caller's: in-process episodes step its logic, distributed ones launch it)."""
    settings = service_settings(method, map_path, goal_object, opts, lockstep)
    return {name: cls(**fields) for name, (cls, fields) in settings.items()}


def environment_overrides(method: Method, opts: StackOptions) -> dict[str, str]:
    """The `IR_<SERVICE>_*` variables of this process's environment that change a lock-step
    episode of `method`: fields of the four services the run leaves to the environment. A
    benchmark row records them, since no flag of the run says so (the simulator's world is
    the benchmark's own, built from its options)."""
    out: dict[str, str] = {}
    for cls, fields in service_settings(method, Path("map"), -1, opts).values():
        out |= env_overrides(cls, fields)
    return dict(sorted(out.items()))


def _weights(method: Method, opts: StackOptions) -> Path:
    """The controller's weights: the options' file, else the method's shipped one."""
    return opts.weights or method.weights_for(opts.scene_version) or ControllerConfig().weights


def build_stack(
    method: Method,
    map_path: Path,
    goal_object: int,
    opts: StackOptions = StackOptions(),
    wire: bool = False,
    model=None,
    controller=None,
) -> InProcess:
    """`model`: the already loaded network of `method` (workers load each weights file once);
    `controller`: the waypoint method of an `expert` bound (evaluation.methods)."""
    cfgs = service_configs(method, map_path, goal_object, opts)
    if method.controller == "expert" and controller is None:
        raise ValueError(
            f"method {method.name!r} needs its expert controller (the scene's geodesic)"
        )
    logics = {
        "perception": logic_for(cfgs["perception"]),
        "planner": PlannerLogic(cfgs["planner"]),
        "controller": ControllerLogic(cfgs["controller"], model=model, method=controller),
        "safety": SafetyLogic(cfgs["safety"]),
    }
    return InProcess(logics, ServiceConfig(max_age_s=0.0), wire=wire)
