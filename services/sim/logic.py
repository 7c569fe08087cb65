"""Simulator service logic (no Zenoh): commands and resets in, camera frames and truth out.

lockstep: each accepted command (whose seq names the latest frame) advances the world by
step_dt and the next frame is published; a lost frame is re-sent after resend_s.
realtime: ticks at camera_hz; the latest command runs until cmd_timeout_s, then the base stops.
replay: publishes a recorded traversal file as a mock camera, ignoring commands.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from services.sim.base_error import BaseError
from services.sim.config import SimServiceConfig
from services.sim.episodes import Episode, make_episodes, opposite_episode
from services.sim.geodesic import Geodesic
from services.sim.odometry import WheelOdometry
from services.sim.scene import generate_scene
from services.sim.sim_config import SimConfig
from services.sim.world import Observation, Simulator
from shared import clock, keys
from shared.messages import (
    CameraFrame,
    Message,
    Odometry,
    SimReset,
    SimTruth,
    VelocityCommand,
)
from shared.odometry import relative
from shared.service import Logic, Reject
from shared.traversal import Traversal, load_traversal

Out = list[tuple[str, Message]]


class SimLogic(Logic):
    inputs = {keys.CMD: (VelocityCommand, "fifo"), keys.SIM_RESET: (SimReset, "fifo")}
    outputs = {keys.FRAME: CameraFrame, keys.SIM_TRUTH: SimTruth, keys.ODOM: Odometry}

    def __init__(
        self, cfg: SimServiceConfig, world: tuple[Simulator, Geodesic] | None = None
    ) -> None:
        """`world`: an already built simulator and geodesic expert of one scene, reused while
        episodes stay in that scene (the benchmark's workers keep one per scene)."""
        self.cfg = cfg
        self.robot_id = cfg.bus.robot_id
        self.sim_cfg = SimConfig(
            width=cfg.width,
            height=cfg.height,
            hfov_deg=cfg.hfov_deg,
            camera_height=cfg.camera_height,
            step_dt=cfg.step_dt,
            scene_version=cfg.scene_version,
        )
        self.tick_hz = cfg.camera_hz if cfg.mode != "lockstep" else 1.0 / cfg.resend_s
        # in real time the base is the last line: it stops at once when safety's token goes
        self.watch = ("safety",) if cfg.mode == "realtime" else ()
        self.seq = 0
        self.sim: Simulator | None = None
        self._owns_sim = world is None
        if world is not None:
            self.sim, self.geo = world
        self.replay: Traversal | None = (
            load_traversal(cfg.replay_path) if cfg.mode == "replay" else None
        )
        self._cmd = (0.0, 0.0)
        self._cmd_time = -np.inf
        self._applied = (0.0, 0.0)  # (v, w) the base drove in the last step
        self.wheels: WheelOdometry | None = None  # its encoders (cfg.odometry), per episode
        self._last_frame: CameraFrame | None = None
        self._last_pub = -np.inf
        self.latency_ms: deque[float] = deque(maxlen=1024)  # camera stamp -> command received
        if self.replay is None and world is None:
            self.load(cfg.scene_seed, cfg.task, cfg.episode_index, cfg.heading_offset_deg)

    # -- episode ----------------------------------------------------------------------------
    def load(
        self, seed: int, task: str, index: int, heading_offset_deg: float | None = None
    ) -> None:
        if self.sim is None or self.sim.scene.seed != seed:
            if self.sim is not None and self._owns_sim:
                self.sim.close()
            self.sim = Simulator(generate_scene(seed, self.sim_cfg.scene_version), self.sim_cfg)
            self.geo = Geodesic(self.sim.scene)
            self._owns_sim = True
        episode = make_episodes(seed, task, index + 1, self.geo)[index]
        if heading_offset_deg is not None:
            episode = opposite_episode(episode, heading_offset_deg)
        self.begin(episode)

    def begin(self, episode: Episode) -> None:
        """Put the robot at the start of `episode` (in the loaded scene); the next observation
        is its step 0."""
        self.episode: Episode = episode
        self.initial_distance = self.geo.distance_to_object(
            self.episode.start_pose[:2], self.episode.goal_object
        )
        self.sim.reset(self.episode.start_pose)
        self.step, self.collisions, self.travelled = 0, 0, 0.0
        self.done = False
        self._cmd, self._cmd_time = (0.0, 0.0), -np.inf
        self._applied = (0.0, 0.0)
        self.base = BaseError(self.cfg.base_error, episode.episode_id)
        sigma = self.cfg.odometry
        self.wheels = None if sigma is None else WheelOdometry(sigma, episode.episode_id)

    def observe(self, now: float) -> Out:
        """Render the current state: the frame and the truth (success, done) of this step."""
        # Colour is rendered only when it is sent: nothing else reads it.
        obs: Observation = self.sim.render(rgb=self.cfg.send_rgb)
        d = self.geo.distance_to_object(obs.pose[:2], self.episode.goal_object)
        success = d == 0.0
        self.done = success or self.step >= self.cfg.max_steps
        # Lock-step frames carry simulated time, so everything downstream that keys on the
        # frame stamp (e.g. the safety layer's obstacle memory) is deterministic.
        # Otherwise the capture time is when the image exists, after rendering.
        stamp = self.step * self.cfg.step_dt if self.cfg.mode == "lockstep" else clock.now()
        header = {"robot_id": self.robot_id, "seq": self.seq, "stamp": stamp}
        pose = tuple(float(p) for p in obs.pose)
        frame = CameraFrame(
            **header,
            rgb=obs.rgb if self.cfg.send_rgb else None,
            depth=obs.depth,
            instances=obs.instances if self.cfg.send_truth else None,
            intrinsics=obs.intrinsics,
            camera_height=obs.camera_height,
            pose=pose if self.cfg.send_truth else None,
            episode_id=self.episode.episode_id,
        )
        truth = SimTruth(
            **header,
            pose=pose,
            geodesic_to_goal=d,
            initial_distance=self.initial_distance,
            shortest=self.episode.shortest_path_length,
            travelled=self.travelled,
            success=success,
            collisions=self.collisions,
            step=self.step,
            episode_id=self.episode.episode_id,
            done=self.done,
            v=self._applied[0],
            w=self._applied[1],
        )
        self._last_frame, self._last_pub = frame, now
        out: Out = [(keys.FRAME, frame), (keys.SIM_TRUTH, truth)]
        if self.wheels is not None:  # first: what reads both has the frame's odometry with it
            wh = self.wheels
            odom = Odometry(**header, pose=wh.pose, v=wh.v, w=wh.w, episode_id=frame.episode_id)
            out.insert(0, (keys.ODOM, odom))
        return out

    def _advance(self, v: float, w: float, dt: float) -> None:
        v, w = self.base.apply(v, w)
        before = None if self.wheels is None else tuple(float(p) for p in self.sim.pose)
        res = self.sim.step(v, w, dt)
        if self.wheels is not None:
            self.wheels.advance(relative(before, tuple(float(p) for p in res.pose)), dt)
        self._applied = (v, w)
        self.step += 1
        self.seq += 1
        self.collisions += int(res.collided)
        self.travelled += res.displacement

    # -- runtime hooks ----------------------------------------------------------------------
    def handle(self, key: str, msg: Message, now: float) -> Out:
        if key == keys.SIM_RESET:
            if self.replay is not None:
                raise Reject("replay_mode", "resets do nothing while replaying a traversal")
            try:
                self.load(msg.scene_seed, msg.task, msg.episode_index, msg.heading_offset_deg)
            except (ValueError, RuntimeError) as e:
                raise Reject("bad_reset", str(e)) from e
            self.seq += 1
            return self.observe(now)
        if self.replay is not None:
            return []
        if not msg.stopped:  # stops are stamped when decided, not by a camera frame
            self.latency_ms.append((now - msg.stamp) * 1e3)
        if self.cfg.mode == "realtime":
            self._cmd, self._cmd_time = (msg.v, msg.w), now
            return []
        if self.done:
            raise Reject(
                "episode_done",
                f"episode {self.episode.episode_id} ended at step {self.step}; send a SimReset",
            )
        if self._last_frame is None:  # e.g. a watchdog stop before the first frame was sent
            raise Reject("no_frame", f"command for frame {msg.seq} before any frame was published")
        if msg.seq != self.seq:
            raise Reject("stale_cmd", f"command for frame {msg.seq}, current frame {self.seq}")
        self._advance(msg.v, msg.w, self.cfg.step_dt)
        return self.observe(now)

    def on_health(self, service: str, alive: bool, now: float) -> Out:
        if service == "safety" and not alive:
            self._cmd, self._cmd_time = (0.0, 0.0), -np.inf  # no command is valid any more
        return []

    def tick(self, now: float) -> Out:
        if self.replay is not None:
            return self._replay_frame(now)
        if self.cfg.mode == "lockstep":
            # the first frame, and a frame that may have been lost, so the loop never stalls
            if self._last_frame is None and self.cfg.wait_for_reset:
                return []
            if self._last_frame is None or (
                not self.done and now - self._last_pub >= self.cfg.resend_s
            ):
                return self.observe(now)
            return []
        if self.done:
            return []
        v, w = self._cmd if now - self._cmd_time <= self.cfg.cmd_timeout_s else (0.0, 0.0)
        self._advance(v, w, 1.0 / self.cfg.camera_hz)
        return self.observe(now)

    def _replay_frame(self, now: float) -> Out:
        t = self.replay
        i = self.seq % len(t.poses)
        frame = CameraFrame(
            robot_id=self.robot_id,
            seq=self.seq,
            stamp=now,
            rgb=t.rgb[i] if self.cfg.send_rgb else None,
            depth=t.depth[i],
            instances=t.instances[i] if self.cfg.send_truth else None,
            intrinsics=tuple(float(x) for x in t.intrinsics),
            camera_height=t.camera_height,
            pose=tuple(float(p) for p in t.poses[i]) if self.cfg.send_truth else None,
            episode_id=f"replay-{t.scene_seed}",
        )
        self.seq += 1
        return [(keys.FRAME, frame)]

    def stats_extra(self) -> dict:
        if self.replay is not None:
            return {"mode": "replay", "frame": self.seq}
        return {
            "mode": self.cfg.mode,
            "episode_id": self.episode.episode_id,
            "step": self.step,
            "collisions": self.collisions,
            "travelled": round(self.travelled, 3),
            "done": self.done,
            "loop_latency_ms_p50": _pct(self.latency_ms, 50),
            "loop_latency_ms_p99": _pct(self.latency_ms, 99),
        }


def _pct(values: deque[float], q: float) -> float:
    return round(float(np.percentile(values, q)), 3) if values else 0.0
