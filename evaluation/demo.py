"""The main job (`make demo`): build a scene, its teach run and map; start the router, the
four services and the simulator in real time as separate processes over Zenoh; run one
Opposite-180 episode (the robot starts facing away from the goal); print the result and
loop latency; write a trajectory PNG and a GIF of the paper's four-panel step figure."""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from shared import codec, keys
from shared.messages import (
    CameraFrame,
    Guidance,
    ServiceStats,
    SimReset,
    SimTruth,
    VelocityCommand,
    Waypoints,
)

CAMERA_HZ = 10.0
MAX_STEPS = 750  # 75 s of robot time at 10 Hz: the benchmark's 300 steps of 0.25 s


@dataclass
class Recorder:
    """Latest message of each kind per frame seq, filled from Zenoh callbacks."""

    gif_every: int = 3
    lock: threading.Lock = field(default_factory=threading.Lock)
    truth: dict[int, SimTruth] = field(default_factory=dict)
    frames: dict[int, CameraFrame] = field(default_factory=dict)
    guidance: dict[int, Guidance] = field(default_factory=dict)
    waypoints: dict[int, Waypoints] = field(default_factory=dict)
    cmds: dict[int, VelocityCommand] = field(default_factory=dict)
    sim_stats: ServiceStats | None = None
    armed: bool = False  # set when the reset is sent
    start_seq: int | None = None  # seq of the reset's first frame (step 0)

    def on(self, key: str, payload: bytes) -> None:
        msg = codec.decode(payload)
        with self.lock:
            if isinstance(msg, SimTruth):
                if self.armed and self.start_seq is None and msg.step == 0:
                    self.start_seq = msg.seq  # the episode restarted: earlier frames are warm-up
                if self.start_seq is not None and msg.seq >= self.start_seq:
                    self.truth[msg.seq] = msg
            elif isinstance(msg, CameraFrame) and msg.seq % self.gif_every == 0:
                self.frames[msg.seq] = msg
            elif isinstance(msg, Guidance):
                self.guidance[msg.seq] = msg
            elif isinstance(msg, Waypoints):
                self.waypoints[msg.seq] = msg
            elif isinstance(msg, VelocityCommand) and not msg.stopped:
                self.cmds[msg.seq] = msg
            elif isinstance(msg, ServiceStats) and msg.service == "sim":
                self.sim_stats = msg

    def last_truth(self) -> SimTruth | None:
        with self.lock:
            return self.truth[max(self.truth)] if self.truth else None


def run_demo(
    seed: int,
    offset_deg: float,
    out: Path,
    timeout_s: float = 240.0,
    method_name: str = "intentreact",
    scene_version: int = 2,
) -> dict:
    from evaluation import methods
    from evaluation.session import SERVICES, StackSession
    from evaluation.stack import StackOptions, default_localizer, imitate_map, service_configs
    from services.sim.config import SimServiceConfig
    from services.sim.scene import generate_scene
    from shared.mapfile import load_map

    method = methods.get(method_name)
    if method.controller != "network":
        raise SystemExit(f"the demo runs a learned controller; {method_name!r} is a baseline")
    weights = method.weights_for(scene_version)
    if not weights.exists():
        raise SystemExit(
            f"{weights} is missing: train it with 'intentreact train run --config full'"
        )
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.time()
    print(
        f"      method {method.name}: weights {weights.parent.name}/{weights.name}, BEV refinement "
        f"{'on' if method.refine else 'off'}"
    )
    print(
        f"[1/4] scene {seed} (version {scene_version}): generating the apartment, its teach "
        "run and object map"
    )
    scene = generate_scene(seed, scene_version)  # for its structure ids and the pictures
    ep, map_path = imitate_map(seed, out / "maps", scene_version)
    if ep.goal_object not in load_map(map_path).node_instance:
        raise SystemExit(
            f"scene {seed}: no teach frame of its first Imitate episode images the goal object "
            f"{ep.goal_object}, so the map has no node to plan to; pick another seed"
        )
    print(
        f"      goal object {ep.goal_object} ({scene.object_by_id(ep.goal_object).category}), "
        f"shortest path {ep.shortest_path_length:.1f} m, map {map_path}"
    )

    stack = StackOptions(
        structure_ids=tuple(scene.structure_ids),
        localize=default_localizer(scene_version),
        scene_version=scene_version,
    )
    cfgs = service_configs(method, map_path, ep.goal_object, stack, lockstep=False)
    cfgs["sim"] = SimServiceConfig(
        mode="realtime",
        scene_version=scene_version,
        camera_hz=CAMERA_HZ,
        scene_seed=seed,
        task="imitate",
        max_steps=MAX_STEPS,
    )
    log_path = out / "services.log"
    rec = Recorder()
    session = StackSession(cfgs, log_path, startup_timeout_s=90)
    print(f"[2/4] starting router + {', '.join(SERVICES)} on {session.endpoint} (logs: {log_path})")
    with session:
        for k in (
            keys.SIM_TRUTH,
            keys.FRAME,
            keys.GUIDANCE,
            keys.WAYPOINTS,
            keys.CMD,
            keys.stats("sim"),
        ):
            session.subscribe(k, rec.on)
        rec.armed = True
        print(f"[3/4] Opposite-{offset_deg:g}: the robot starts facing away from the goal")
        session.reset(
            SimReset(
                scene_seed=seed, task="imitate", episode_index=0, heading_offset_deg=offset_deg
            )
        )
        deadline, last_print = time.monotonic() + timeout_s, 0.0
        while time.monotonic() < deadline:
            t = rec.last_truth()
            if t is not None and t.done:
                break
            if t is not None and time.monotonic() - last_print > 3:
                last_print = time.monotonic()
                print(
                    f"      step {t.step:4d}  distance to goal {t.geodesic_to_goal:5.2f} m  "
                    f"travelled {t.travelled:5.2f} m  collisions {t.collisions}"
                )
            time.sleep(0.05)
        time.sleep(1.2)  # one more stats period for the final latency figures

    t = rec.last_truth()
    if t is None:
        raise SystemExit(f"no simulator truth received; see {log_path}")
    spl = float(t.success) * t.shortest / max(t.travelled, t.shortest)
    extra = rec.sim_stats.extra if rec.sim_stats else {}
    result = {
        "method": method.name,
        "scene_seed": seed,
        "heading_offset_deg": offset_deg,
        "success": bool(t.success),
        "spl": round(spl, 3),
        "steps": t.step,
        "travelled_m": round(t.travelled, 2),
        "shortest_m": round(t.shortest, 2),
        "final_distance_m": round(t.geodesic_to_goal, 2),
        "collisions": t.collisions,
        "loop_latency_ms_p50": extra.get("loop_latency_ms_p50"),
        "loop_latency_ms_p99": extra.get("loop_latency_ms_p99"),
    }
    print("[4/4] writing the trajectory picture and the step animation")
    write_outputs(rec, scene, ep, result, out)
    result["seconds"] = round(time.time() - t_start, 1)
    (out / "result.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
    return result


def write_outputs(rec: Recorder, scene, ep, result: dict, out: Path) -> None:
    import imageio.v2 as imageio

    from evaluation.episode import EpisodeResult, StepRecord
    from evaluation.panels import step_figure
    from evaluation.trajectory_plot import plot_trajectory
    from services.sim.episodes import opposite_episode

    seqs = sorted(rec.truth)
    traj = []
    for s in seqs:
        tr, wp, cmd = rec.truth[s], rec.waypoints.get(s), rec.cmds.get(s)
        traj.append(
            StepRecord(
                pose=tuple(tr.pose),
                v=cmd.v if cmd else 0.0,
                w=cmd.w if cmd else 0.0,
                intent=tuple(wp.intent) if wp else (0.0, 0.0),
                intent_valid=wp is not None and not wp.fallback,
                refined=bool(cmd and cmd.refined),
                stopped=cmd is None,
                raw_waypoint=tuple(cmd.raw_waypoint) if cmd else (0.0, 0.0),
                refined_waypoint=tuple(cmd.refined_waypoint) if cmd else (0.0, 0.0),
            )
        )
    shown = opposite_episode(ep, result["heading_offset_deg"])
    res = EpisodeResult(
        episode_id=ep.episode_id,
        scene_seed=ep.scene_seed,
        task="opposite",
        index=0,
        method=result["method"],
        experiment="demo",
        success=result["success"],
        steps=result["steps"],
        shortest=result["shortest_m"],
        travelled=result["travelled_m"],
        initial_distance=rec.truth[seqs[0]].initial_distance if seqs else 0.0,
        final_distance=result["final_distance_m"],
        collisions=result["collisions"],
        heading_offset_deg=result["heading_offset_deg"],
        trajectory=traj,
    )
    plot_trajectory(scene, shown, res, out / "trajectory.png")
    frames = []
    for s in sorted(rec.frames):
        if rec.start_seq is None or s < rec.start_seq:
            continue  # warm-up frames before the episode's reset
        frames.append(
            step_figure(rec.frames[s], rec.guidance.get(s), rec.waypoints.get(s), rec.cmds.get(s))
        )
    if frames:
        imageio.mimsave(out / "run.gif", frames[:400], duration=rec.gif_every / CAMERA_HZ, loop=0)
    print(f"      {out / 'trajectory.png'}  {out / 'run.gif'} ({len(frames)} frames)")
