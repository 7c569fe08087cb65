"""One closed-loop episode in lock-step: render -> the service logics -> velocity command ->
simulator step, with the oracle stop of the paper (within 1 m of the goal, at most 300
steps). Returns the numbers the metrics need, and the trajectory when asked."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from services.sim.episodes import Episode
from services.sim.geodesic import Geodesic
from services.sim.world import Simulator
from shared import keys
from shared.inproc import InProcess
from shared.messages import CameraFrame, Guidance, VelocityCommand, Waypoints

MAX_STEPS = 300
CONTROL_DT = 0.25  # s per command step (4 Hz, like the GNM/ViNT deployment)
SUCCESS_DISTANCE = 0.0  # geodesic metres to the goal region (free cells within 1 m of the goal)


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


def frame_of(sim: Simulator, step: int, episode_id: str, rgb: bool = False) -> CameraFrame:
    obs = sim.render()
    return CameraFrame(
        seq=step,
        stamp=step * CONTROL_DT,  # simulated time, as the lock-step sim service stamps frames
        rgb=obs.rgb if rgb else None,
        depth=obs.depth,
        instances=obs.instances,
        intrinsics=tuple(float(v) for v in obs.intrinsics),
        camera_height=float(obs.camera_height),
        pose=tuple(float(v) for v in obs.pose),
        episode_id=episode_id,
    )


def run_episode(
    ep: Episode,
    stack: InProcess,
    sim: Simulator,
    geo: Geodesic,
    method: str,
    experiment: str = "",
    intent_bias_deg: float = 0.0,
    record: bool = False,
    max_steps: int = MAX_STEPS,
    on_step=None,
) -> EpisodeResult:
    t0 = time.perf_counter()
    sim.reset(ep.start_pose)
    d0 = geo.distance_to_object(tuple(ep.start_pose[:2]), ep.goal_object)
    travelled, collisions, steps, success = 0.0, 0, 0, d0 <= SUCCESS_DISTANCE
    traj: list[StepRecord] = []
    while not success and steps < max_steps:
        frame = frame_of(sim, steps, ep.episode_id, rgb=on_step is not None)
        out = stack.publish(keys.FRAME, frame)
        cmd = next((m for k, m in out if k == keys.CMD and isinstance(m, VelocityCommand)), None)
        v, w = (cmd.v, cmd.w) if cmd is not None else (0.0, 0.0)
        res = sim.step(v, w, dt=CONTROL_DT)
        steps += 1
        travelled += res.displacement
        collisions += int(res.collided)
        if record or on_step is not None:
            g = next((m for k, m in out if isinstance(m, Guidance)), None)
            wp = next((m for k, m in out if isinstance(m, Waypoints)), None)
            rec = StepRecord(
                pose=tuple(float(x) for x in frame.pose),
                v=v,
                w=w,
                intent=tuple(wp.intent) if wp is not None else (0.0, 0.0),
                intent_valid=bool(g.intent_valid) if g is not None else False,
                refined=bool(cmd.refined) if cmd else False,
                stopped=bool(cmd.stopped) if cmd else True,
                raw_waypoint=tuple(cmd.raw_waypoint) if cmd else (0.0, 0.0),
                refined_waypoint=tuple(cmd.refined_waypoint) if cmd else (0.0, 0.0),
            )
            traj.append(rec)
            if on_step is not None:
                on_step(steps, frame, out, rec)
        success = geo.distance_to_object(tuple(res.pose[:2]), ep.goal_object) <= SUCCESS_DISTANCE
    d_t = geo.distance_to_object(tuple(sim.pose[:2]), ep.goal_object)
    return EpisodeResult(
        episode_id=ep.episode_id,
        scene_seed=ep.scene_seed,
        task=ep.task,
        index=ep.index,
        method=method,
        experiment=experiment,
        success=bool(success),
        steps=steps,
        shortest=float(ep.shortest_path_length),
        travelled=float(travelled),
        initial_distance=float(d0),
        final_distance=float(d_t),
        collisions=collisions,
        heading_offset_deg=float(ep.heading_offset_deg),
        intent_bias_deg=intent_bias_deg,
        wall_s=time.perf_counter() - t0,
        trajectory=traj,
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
