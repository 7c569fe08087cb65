"""`intentreact bench --distributed`: the same episodes through the real services over Zenoh
(router + perception + planner + controller + safety + lock-step simulator, each its own
process, launched from docker-compose.yml like `intentreact up`). For the same seeds it must
reproduce the in-process trajectories exactly; one launch per episode keeps every service's
state fresh, so it is meant for checks on a few seeds, not the full run."""

from __future__ import annotations

import time
from pathlib import Path

from evaluation import methods as method_registry
from evaluation.episode import EpisodeResult, StepRecord, episode_result, sim_config
from evaluation.experiments import Job
from evaluation.session import StackSession
from evaluation.stack import StackOptions, service_configs
from shared.messages import SimReset
from shared.service import ServiceConfig


def episode_configs(
    job: Job,
    map_path: Path,
    goal_object: int,
    opts: StackOptions,
    max_steps: int,
    scene_version: int = 1,
    base_error: float = 0.0,
    odometry: float | None = None,
) -> dict[str, ServiceConfig]:
    """The typed configs of this episode: those of the in-process stack plus the lock-step
    simulator service waiting for the reset."""
    cfgs = service_configs(method_registry.get(job.method), map_path, goal_object, opts)
    estimated = opts.perception == "estimated"  # colour frames, and no ids or pose in them
    cfgs["sim"] = sim_config(max_steps, rgb=estimated, truth=not estimated).model_copy(
        update={
            "scene_seed": job.scene_seed,
            "task": job.task,
            "episode_index": job.index,
            "wait_for_reset": True,
            "resend_s": 30.0,  # a lost frame is re-sent; in lock-step nothing else is due
            "scene_version": scene_version,
            "base_error": base_error,
            "odometry": odometry,
        }
    )
    return cfgs


def run_distributed(
    job: Job,
    ep,
    base,
    map_path: Path,
    opts: StackOptions,
    max_steps: int,
    log_dir: Path,
    timeout_s: float = 600.0,
    scene_version: int = 1,
    goal_object: int | None = None,
    base_error: float = 0.0,
    odometry: float | None = None,
) -> EpisodeResult:
    """`goal_object`: the map's goal node when it is not the episode's true object (an
    estimated map's goal is the estimated object covering it)."""
    t0 = time.perf_counter()
    goal = base.goal_object if goal_object is None else goal_object
    cfgs = episode_configs(
        job, map_path, goal, opts, max_steps, scene_version, base_error, odometry
    )
    bias_deg = opts.intent_bias_deg
    log_path = log_dir / f"{job.key.replace('|', '_')}.log"
    with StackSession(cfgs, log_path) as stack:
        offset = ep.heading_offset_deg if job.experiment == "opposite" else None
        stack.reset(
            SimReset(
                scene_seed=job.scene_seed,
                task=job.task,
                episode_index=job.index,
                heading_offset_deg=offset,
            )
        )
        if not stack.wait_done(timeout_s):
            raise RuntimeError(f"episode {job.key} did not finish in {timeout_s} s; see {log_path}")
        truths = dict(stack.truths)
    steps = sorted(truths)
    last = truths[steps[-1]]
    traj = [
        StepRecord(
            pose=tuple(truths[s].pose),
            v=0.0,
            w=0.0,
            intent=(0.0, 0.0),
            intent_valid=False,
            refined=False,
            stopped=False,
            raw_waypoint=(0.0, 0.0),
            refined_waypoint=(0.0, 0.0),
        )
        for s in steps[:-1]
    ]
    return episode_result(
        ep, last, job.method, job.experiment, bias_deg, time.perf_counter() - t0, traj
    )
