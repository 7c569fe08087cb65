"""`intentreact bench --distributed`: the same episodes through the real services over Zenoh
(router + perception + planner + controller + safety + lock-step simulator, each its own
process, launched from docker-compose.yml like `intentreact up`). For the same seeds it must
reproduce the in-process trajectories exactly; one launch per episode keeps every service's
state fresh, so it is meant for checks on a few seeds, not the full run."""

from __future__ import annotations

import threading
import time
from pathlib import Path

from services.evaluation import methods as method_registry
from services.evaluation.episode import CONTROL_DT, EpisodeResult, StepRecord
from services.evaluation.experiments import Job
from shared import codec, keys
from shared.messages import SimReset, SimTruth

SERVICES = ("perception", "planner", "controller", "safety", "sim")


def episode_env(
    job: Job, map_path: Path, goal_object: int, bias_deg: float, max_steps: int
) -> dict[str, str]:
    """The environment the services read for this episode (compose-style configuration)."""
    m = method_registry.get(job.method)
    env = {
        "IR_PERCEPTION_MAP_PATH": str(map_path),
        "IR_PLANNER_MAP_PATH": str(map_path),
        "IR_PLANNER_GOAL_OBJECT": str(goal_object),
        "IR_PLANNER_INTENT_BIAS_DEG": str(bias_deg),
        "IR_CONTROLLER_METHOD": m.controller,
        "IR_CONTROLLER_THREADS": "1",
        "IR_SAFETY_REFINE": str(m.refine).lower(),
        # lock-step: the world waits for the command, so a slow first frame is not stale
        "IR_SAFETY_DEPTH_TIMEOUT_S": "30",
        "IR_SAFETY_WAYPOINT_TIMEOUT_S": "30",
        "IR_SIM_MODE": "lockstep",
        "IR_SIM_WAIT_FOR_RESET": "true",
        "IR_SIM_RESEND_S": "30",
        "IR_SIM_STEP_DT": str(CONTROL_DT),
        "IR_SIM_MAX_STEPS": str(max_steps),
        "IR_SIM_SCENE_SEED": str(job.scene_seed),
        "IR_SIM_TASK": job.task,
        "IR_SIM_EPISODE_INDEX": str(job.index),
        "IR_SIM_SEND_RGB": "false",
    }
    if m.weights_path is not None:
        env["IR_CONTROLLER_WEIGHTS"] = str(m.weights_path)
    # lock-step frames carry simulated time: wall-clock staleness does not apply
    for service in ("perception", "planner", "controller", "safety"):
        env[f"IR_{service.upper()}_MAX_AGE_S"] = "0"
    return env


def run_distributed(
    job: Job,
    ep,
    base,
    map_path: Path,
    bias_deg: float,
    max_steps: int,
    log_dir: Path,
    timeout_s: float = 600.0,
) -> EpisodeResult:
    from shared.bus import Bus, BusSettings
    from shared.launcher import Launcher, free_port

    port = free_port()
    log_dir.mkdir(parents=True, exist_ok=True)
    log_path = log_dir / f"{job.key.replace('|', '_')}.log"
    launcher = Launcher(
        port=port,
        profiles=("sim",),
        log_path=log_path,
        env=episode_env(job, map_path, base.goal_object, bias_deg, max_steps),
    )
    truths: dict[int, SimTruth] = {}
    done = threading.Event()

    def on_truth(_key: str, payload: bytes) -> None:
        t = codec.decode(payload, SimTruth)
        truths[t.step] = t
        if t.done:
            done.set()

    t0 = time.perf_counter()
    launcher.start()
    try:
        with Bus(BusSettings(connect=[f"tcp/127.0.0.1:{port}"], connect_timeout_ms=20000)) as bus:
            sub = bus.subscribe(keys.SIM_TRUTH, on_truth)
            deadline = time.monotonic() + 120
            while {s.split("/", 1)[1] for s in bus.alive(keys.HEALTH_ALL)} < set(SERVICES):
                if time.monotonic() > deadline:
                    raise RuntimeError(f"services not up after 120 s; see {log_path}")
                time.sleep(0.1)
            offset = ep.heading_offset_deg if job.experiment == "opposite" else None
            bus.publish(
                keys.SIM_RESET,
                SimReset(
                    scene_seed=job.scene_seed,
                    task=job.task,
                    episode_index=job.index,
                    heading_offset_deg=offset,
                ),
            )
            if not done.wait(timeout_s):
                raise RuntimeError(
                    f"episode {job.key} did not finish in {timeout_s} s; see {log_path}"
                )
            sub.undeclare()
    finally:
        launcher.stop()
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
    return EpisodeResult(
        episode_id=ep.episode_id,
        scene_seed=job.scene_seed,
        task=ep.task,
        index=job.index,
        method=job.method,
        experiment=job.experiment,
        success=bool(last.success),
        steps=last.step,
        shortest=float(ep.shortest_path_length),
        travelled=float(last.travelled),
        initial_distance=float(truths[steps[0]].initial_distance),
        final_distance=float(last.geodesic_to_goal),
        collisions=last.collisions,
        heading_offset_deg=float(ep.heading_offset_deg),
        intent_bias_deg=bias_deg,
        wall_s=time.perf_counter() - t0,
        trajectory=traj,
    )
