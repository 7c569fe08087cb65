"""One closed-loop episode in lock-step: the sim service's logic renders a frame -> the other
service logics -> velocity command -> the sim logic steps, with the oracle stop of the paper
(within 1 m of the goal, at most 300 steps). Returns the numbers the metrics need, and the
trajectory when asked."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from services.sim.config import SimServiceConfig
from services.sim.episodes import Episode
from services.sim.geodesic import Geodesic
from services.sim.logic import SimLogic
from services.sim.world import Simulator
from shared import keys
from shared.inproc import InProcess
from shared.messages import Guidance, PerceptionObjects, SimTruth, VelocityCommand, Waypoints
from shared.service import ServiceCore

MAX_STEPS = 300
CONTROL_DT = 0.25  # s per command step (4 Hz, like the GNM/ViNT deployment)


@dataclass
class StepRecord:
    pose: tuple[float, float, float]
    v: float
    w: float
    intent: tuple[float, float]
    intent_valid: bool
    refined: bool
    stopped: bool
    raw_waypoint: tuple[float, float]
    refined_waypoint: tuple[float, float]
    reason: str = ""  # the safety layer's for the command (free, rotate, escape, ...)
    # the pose perception estimated for the step's frame (x, y, yaw); None where none was made
    estimated_pose: tuple[float, float, float] | None = None


@dataclass
class EpisodeResult:
    episode_id: str
    scene_seed: int
    task: str
    index: int
    method: str
    experiment: str
    success: bool
    steps: int
    shortest: float  # l
    travelled: float  # p
    initial_distance: float  # d_0
    final_distance: float  # d_T
    collisions: int
    heading_offset_deg: float = 0.0
    intent_bias_deg: float = 0.0
    wall_s: float = 0.0
    trajectory: list[StepRecord] = field(default_factory=list)

    def row(self) -> dict:
        d = asdict(self)
        d.pop("trajectory")
        return d


def sim_config(
    max_steps: int = MAX_STEPS,
    rgb: bool = False,
    scene_version: int = 1,
    truth: bool = True,
    base_error: float = 0.0,
    odometry: float | None = None,
) -> SimServiceConfig:
    """The lock-step simulator service's settings for benchmark episodes; `truth`: instance
    ids and pose in the camera frame (GT perception); `base_error`: how far the base strays
    from its commands (services/sim/base_error.py); `odometry`: the error of the odometry it
    publishes (services/sim/odometry.py; None: none)."""
    return SimServiceConfig(
        mode="lockstep",
        step_dt=CONTROL_DT,
        max_steps=max_steps,
        send_rgb=rgb,
        send_truth=truth,
        scene_version=scene_version,
        base_error=base_error,
        odometry=odometry,
        max_age_s=0.0,
    )


def sim_logic_for(
    sim: Simulator,
    geo: Geodesic,
    max_steps: int = MAX_STEPS,
    rgb: bool = False,
    truth: bool = True,
    base_error: float = 0.0,
    odometry: float | None = None,
) -> SimLogic:
    """The sim service's own logic over an already built world (reused per scene)."""
    cfg = sim_config(max_steps, rgb, sim.scene.version, truth, base_error, odometry)
    return SimLogic(cfg, world=(sim, geo))


def run_episode(
    ep: Episode,
    stack: InProcess,
    sim: SimLogic,
    method: str,
    experiment: str = "",
    intent_bias_deg: float = 0.0,
    record: bool = False,
) -> EpisodeResult:
    """Step `ep` through the sim service's logic and the in-process `stack` until the sim
    says done (success, or its max_steps). Success, the Opposite start and frame stamping
    are the sim service's, exactly as in a distributed run."""
    t0 = time.perf_counter()
    sim_core = ServiceCore("sim", sim.cfg, sim)
    sim.begin(ep)
    out = sim.observe(time.time())
    traj: list[StepRecord] = []
    while True:
        frame = next(m for k, m in out if k == keys.FRAME)
        truth = next(m for k, m in out if k == keys.SIM_TRUTH)
        if truth.done:
            break
        now = time.time()
        stack.publish(keys.SIM_TRUTH, truth, now)  # read only by GT-PR's evaluation localiser
        for key, odom in out:
            if key == keys.ODOM:  # the base's odometry, before the frame it goes with
                stack.publish(keys.ODOM, odom, now)
        published = stack.publish(keys.FRAME, frame, now)
        cmd = next((m for k, m in published if isinstance(m, VelocityCommand)), None)
        if record:
            traj.append(_record(truth, published, cmd))
        if cmd is None:  # nothing came out of the stack: the robot holds still
            cmd = VelocityCommand(**frame.header(), v=0.0, w=0.0, stopped=True, reason="no_cmd")
            cmd.robot_id = sim.cfg.bus.robot_id
        out = sim_core.on_message(keys.CMD, cmd, now, "fifo")
        if not out:
            raise RuntimeError(
                f"episode {ep.episode_id}: the simulator refused the command for frame "
                f"{cmd.seq}: {sim_core.counters.rejected}"
            )
    return episode_result(
        ep, truth, method, experiment, intent_bias_deg, time.perf_counter() - t0, traj
    )


def episode_result(
    ep: Episode,
    last: SimTruth,
    method: str,
    experiment: str,
    intent_bias_deg: float,
    wall_s: float,
    trajectory: list[StepRecord],
) -> EpisodeResult:
    """The episode's numbers from the simulator's truth at its last step."""
    return EpisodeResult(
        episode_id=ep.episode_id,
        scene_seed=ep.scene_seed,
        task=ep.task,
        index=ep.index,
        method=method,
        experiment=experiment,
        success=bool(last.success),
        steps=last.step,
        shortest=float(ep.shortest_path_length),
        travelled=float(last.travelled),
        initial_distance=float(last.initial_distance),
        final_distance=float(last.geodesic_to_goal),
        collisions=last.collisions,
        heading_offset_deg=float(ep.heading_offset_deg),
        intent_bias_deg=intent_bias_deg,
        wall_s=wall_s,
        trajectory=trajectory,
    )


def _record(truth: SimTruth, out: list, cmd: VelocityCommand | None) -> StepRecord:
    g = next((m for _, m in out if isinstance(m, Guidance)), None)
    wp = next((m for _, m in out if isinstance(m, Waypoints)), None)
    seen = next((m for _, m in out if isinstance(m, PerceptionObjects)), None)
    return StepRecord(
        pose=tuple(float(x) for x in truth.pose),
        v=cmd.v if cmd else 0.0,
        w=cmd.w if cmd else 0.0,
        intent=tuple(wp.intent) if wp is not None else (0.0, 0.0),
        intent_valid=bool(g.intent_valid) if g is not None else False,
        refined=bool(cmd.refined) if cmd else False,
        stopped=bool(cmd.stopped) if cmd else True,
        raw_waypoint=tuple(cmd.raw_waypoint) if cmd else (0.0, 0.0),
        refined_waypoint=tuple(cmd.refined_waypoint) if cmd else (0.0, 0.0),
        reason=cmd.reason if cmd else "no_cmd",
        estimated_pose=tuple(float(x) for x in seen.pose) if seen is not None else None,
    )


def summary_arrays(results: list[EpisodeResult]) -> dict[str, np.ndarray]:
    return {
        "success": np.array([r.success for r in results]),
        "shortest": np.array([r.shortest for r in results]),
        "travelled": np.array([r.travelled for r in results]),
        "final_dist": np.array([r.final_distance for r in results]),
        "initial_dist": np.array([r.initial_distance for r in results]),
        "steps": np.array([r.steps for r in results]),
    }
