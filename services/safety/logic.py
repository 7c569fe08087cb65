"""Safety logic (no Zenoh): latest depth frame -> BEV grid, latest waypoints -> refined
waypoint -> velocity command; a watchdog stops the robot when inputs go stale or the
controller's liveliness token disappears, and lets it drive again when they return.

A spin escape breaks the one loop the refinement cannot: the controller asks for a direction
beside a wall, the refinement turns toward the open side, the controller asks back, and the
robot turns on the spot for the rest of the episode. After one full turn on the spot without
1 m of progress it drives 1 m along the free BEV path toward the intent (`escape_toward`;
or toward the most open direction in view, or the open one nearest the intent), then follows
the controller again.

Freshness is judged by receive time (`now` of the runtime), not by the upstream stamps, so
clock offsets between hosts cannot make stale input look fresh. The camera pose of a frame is
taken as the robot pose (camera on the robot's vertical axis)."""

from __future__ import annotations

import logging
import math
from collections import Counter

import numpy as np

from services.safety.arc_check import limit_speed
from services.safety.config import SafetyConfig
from services.safety.control_law import Limits, control_law
from services.safety.local_path import PathParams
from services.safety.memory import FloorMemory, ObstacleMemory, Odometry
from services.safety.refine import (
    Refinement,
    RefineParams,
    follow_path,
    free_distance,
    refine_waypoint,
)
from shared import keys
from shared.bev import FREE, Bev, BevBuilder, BevParams, GridSpec
from shared.messages import CameraFrame, Message, VelocityCommand, Waypoints
from shared.messages import Odometry as BaseOdometry
from shared.odometry import FrameMotion
from shared.service import Logic

Out = list[tuple[str, Message]]
log = logging.getLogger("intentreact.safety")


# the services whose liveliness tokens safety watches, nearest first: while one is gone the
# robot holds still (its reason names it), without waiting for the waypoint timeout
UPSTREAM = ("controller", "planner", "perception")


class SafetyLogic(Logic):
    outputs = {keys.CMD: VelocityCommand}
    watch = UPSTREAM  # losing any of them stops the robot at once

    def __init__(self, cfg: SafetyConfig | None = None) -> None:
        self.cfg = cfg = cfg or SafetyConfig()
        self.inputs = {
            keys.FRAME: (CameraFrame, "latest"),
            keys.WAYPOINTS: (Waypoints, "latest"),
            keys.TELEOP: (VelocityCommand, "latest"),
            keys.ODOM: (BaseOdometry, "fifo"),  # the base's own odometry, where it has one
        }
        self.tick_hz = cfg.tick_hz
        spec = GridSpec(cfg.cell, cfg.forward, cfg.behind, cfg.lateral)
        self._cell_x, self._cell_y = spec.centers()
        self.builder = BevBuilder(
            BevParams(
                spec=spec,
                pixel_stride=cfg.pixel_stride,
                max_range=cfg.max_range,
                floor_tol=cfg.floor_tol,
                robot_height=cfg.robot_height,
                height_margin=cfg.height_margin,
                robot_radius=cfg.robot_radius,
                inflation_margin=cfg.inflation_margin,
                blind_radius=cfg.blind_radius,
            )
        )
        self.refine_params = RefineParams(
            min_distance=cfg.min_distance,
            search_deg=cfg.search_deg,
            search_step_deg=cfg.search_step_deg,
            path_fallback=cfg.path_fallback,
            trapped=cfg.trapped,
            behind=cfg.behind_waypoint,
            behind_deg=cfg.behind_waypoint_deg,
            path=PathParams(reach=cfg.path_reach),
        )
        self.limits = Limits(
            cfg.k_v, cfg.k_w, cfg.v_max, cfg.w_max, cfg.smoothing, reverse_deg=cfg.reverse_deg
        )
        self.memory = ObstacleMemory(cfg.memory_s)
        self.floor = FloorMemory(cfg.escape_memory_s) if cfg.escape_memory_s > 0 else None
        self._pose: tuple[float, float, float] | None = None  # the latest frame's
        self._pose_stamp = 0.0
        self.odometry = Odometry() if cfg.pose_source == "odometry" else None
        self.motion = FrameMotion(cfg.base_odometry)  # the base's own measure, where it has one
        self.bev: Bev | None = None
        self._frame_at: float | None = None
        self._waypoints: Waypoints | None = None
        self._waypoints_at: float | None = None
        self._lost: set[str] = set()  # upstream services whose token is gone; the runtime's
        # watch delivers the current state first
        self.hold = ""  # why the robot is held still (no plan), logged once per reason
        self._previous = (0.0, 0.0)
        self._spun = 0.0  # radians turned on the spot since the robot last translated
        self._moved = self._turned = self._escape_left = 0.0  # the spin escape's state
        self._last_stamp: float | None = None
        self._frame_seq: int | None = None
        self._pending: Waypoints | None = None  # waypoints whose own frame is not here yet
        self._depth_missing = False  # the latest frame had no valid depth pixel
        self._teleop: VelocityCommand | None = None
        self._teleop_at = -np.inf
        self.waited_for_frame = 0
        self.reasons: Counter[str] = Counter()

    # --- inputs -------------------------------------------------------------------------
    def handle(self, key: str, msg: Message, now: float) -> Out:
        if key == keys.FRAME:
            assert isinstance(msg, CameraFrame)
            if self.odometry is None and msg.pose is None:
                # a camera without a pose (estimated perception, a real robot's camera):
                # the obstacle memory follows odometry from here on
                log.warning(
                    "service=safety frames carry no pose: obstacle memory follows odometry "
                    "(IR_SAFETY_POSE_SOURCE=odometry says so from the start)"
                )
                self.odometry = Odometry()
            pose = msg.pose
            if self.odometry is not None:  # what the base measured or was commanded since
                measured = self.motion.between(msg.stamp, msg.episode_id)
                if measured is not None:
                    pose = self.odometry.follow(msg.stamp, measured)
                else:
                    pose = self.odometry.advance(msg.stamp, *self._previous)
            if self.cfg.build_bev:
                self._grid(msg, pose)
            self._frame_at = now
            self._frame_seq = msg.seq
            # A camera without depth sends zeros: nothing seen means no free space, not the
            # blind zone's assumed-free disc (which alone would let the robot creep forward).
            self._depth_missing = not bool(np.any(msg.depth > 0.01))
            if self._pending is not None and self._pending.seq <= msg.seq:
                self._pending = None
                return [(keys.CMD, self._command(now))]
            return []
        if key == keys.ODOM:
            assert isinstance(msg, BaseOdometry)
            self.motion.odometry(msg)
            return []
        if key == keys.TELEOP:
            assert isinstance(msg, VelocityCommand)
            self._teleop, self._teleop_at = msg, now
            return [(keys.CMD, self._teleop_command(msg, now))]
        if key == keys.WAYPOINTS:
            assert isinstance(msg, Waypoints)
            self._waypoints, self._waypoints_at = msg, now
            if self._teleop_fresh(now):
                return []  # the operator drives; the controller's waypoints wait
            fresh = not self._stale_reason(now)  # a stop is decided at once, never held
            if fresh and self._frame_seq is not None and msg.seq > self._frame_seq:
                # The waypoints overtook the frame they derive from (it reaches this process
                # straight from the camera, they through three stages; under CPU load the
                # frame can be the later one). Deciding now would use the previous frame's
                # BEV, so a run would depend on scheduling: pair them when the frame lands.
                # A lost frame costs nothing extra: the next one releases them, and the
                # watchdog stops the robot when frames stop.
                self._pending = msg
                self.waited_for_frame += 1
                return []
            self._pending = None
            return [(keys.CMD, self._command(now))]
        return []

    def _grid(self, msg: CameraFrame, pose: tuple[float, float, float] | None) -> None:
        """The frame's BEV grid, with the obstacle and floor memories it reads and feeds."""
        remembered = self.memory.recall(pose, msg.stamp)
        self.bev = self.builder.build(msg.depth, msg.intrinsics, msg.camera_height, remembered)
        self.memory.add(self.bev.obstacle_xy, pose, msg.stamp)
        if self.floor is not None:
            st = self.floor.stride
            free = self.bev.state[::st, ::st] == FREE
            self.floor.add(
                np.stack([self._cell_x[::st, ::st][free], self._cell_y[::st, ::st][free]], axis=1),
                self.bev.obstacle_xy,
                pose,
                msg.stamp,
            )
            self._pose, self._pose_stamp = pose, msg.stamp

    def tick(self, now: float) -> Out:
        """Watchdog: while an input is stale, send a stop every tick (the base keeps braking)."""
        if self._teleop_fresh(now):
            reason = self._depth_reason(now)
            return [(keys.CMD, self._stop(reason, now))] if reason else []
        reason = self._stale_reason(now)
        return [(keys.CMD, self._stop(reason, now))] if reason else []

    def on_health(self, service: str, alive: bool, now: float) -> Out:
        if service not in UPSTREAM:
            return []
        if alive:
            self._lost.discard(service)
            return []
        self._lost.add(service)
        self._waypoints = None  # waypoints from before the loss must never be executed again
        return [(keys.CMD, self._stop(f"{service}_lost", now))]

    def stats_extra(self) -> dict:
        return {
            "reasons": dict(self.reasons),
            "memory_points": len(self.memory),
            "floor_points": len(self.floor) if self.floor is not None else 0,
            "hold": self.hold,
            "waited_for_frame": self.waited_for_frame,
            "motion_from": dict(self.motion.counts),
        }

    # --- decisions ----------------------------------------------------------------------
    def _stale_reason(self, now: float) -> str:
        for service in UPSTREAM:
            if service in self._lost:
                return f"{service}_lost"
        if self._waypoints is None or now - self._waypoints_at > self.cfg.waypoint_timeout_s:
            return "stale_waypoints"
        return self._depth_reason(now)

    def _depth_reason(self, now: float) -> str:
        if self._frame_at is None or now - self._frame_at > self.cfg.depth_timeout_s:
            return "stale_depth"
        if self._depth_missing:
            return "no_depth"
        return ""

    def _teleop_fresh(self, now: float) -> bool:
        return self._teleop is not None and now - self._teleop_at <= self.cfg.teleop_timeout_s

    def _teleop_command(self, msg: VelocityCommand, now: float) -> VelocityCommand:
        """The operator's (v, w) through the same limits as the controller's: clamped to
        v_max / w_max, forward only (the camera does not see behind the robot), slowed or
        stopped by the arc check on the BEV; stale or missing depth stops."""
        reason = self._depth_reason(now) or ("" if self.bev is not None else "no_grid")
        if reason:
            return self._stop(reason, now)
        w = float(np.clip(msg.w, -self.cfg.w_max, self.cfg.w_max))
        v = float(np.clip(msg.v, 0.0, self.cfg.v_max))
        v_safe = limit_speed(self.bev, v, w, self.cfg.brake_horizon_s)
        reason = "teleop" if v_safe == v else "teleop+slowed"
        self._previous = (v_safe, w)
        self.reasons[reason] += 1
        return VelocityCommand(
            robot_id=self.cfg.bus.robot_id,
            seq=self._frame_seq or 0,
            stamp=now,
            v=v_safe,
            w=w,
            raw_waypoint=(0.0, 0.0),
            refined_waypoint=(0.0, 0.0),
            refined=v_safe != v,
            stopped=False,
            reason=reason,
            bev=self._bev_image(),
        )

    def _command(self, now: float) -> VelocityCommand:
        reason = self._stale_reason(now)
        if reason:
            return self._stop(reason, now)
        wp = self._waypoints
        if wp.hold:
            if wp.hold != self.hold:
                log.warning("service=safety holding the robot: %s", wp.hold)
            self.hold = wp.hold
            return self._stop("no_plan", now)
        self.hold = ""
        row = wp.waypoints[self.cfg.waypoint_index]
        raw = (float(row[0]), float(row[1]))
        if not self.cfg.refine:
            return self._unrefined(wp, raw)
        ref = refine_waypoint(self.bev, raw, self.refine_params, self._toward(wp))
        if self.cfg.escape_turns > 0:
            ref = self._escape(ref, wp)
        if ref.stopped:
            return self._stop(ref.reason, now, raw)
        v, w = self._control(wp, ref.waypoint, ref.turn_in_place)
        v_safe = limit_speed(self.bev, v, w, self.cfg.brake_horizon_s)
        reason = ref.reason if v_safe == v else f"{ref.reason}+slowed"
        v = v_safe
        self._previous = (v, w)
        self.reasons[reason] += 1
        return VelocityCommand(
            **wp.header(),
            v=v,
            w=w,
            raw_waypoint=raw,
            refined_waypoint=ref.waypoint,
            refined=ref.refined,
            stopped=False,
            reason=reason,
            bev=self._bev_image(),
        )

    def _escape(self, ref: Refinement, wp: Waypoints) -> Refinement:
        """After `escape_turns` full turns on the spot without `escape_m` of progress, drive
        `escape_m` where `escape_toward` says, then hand back to `ref`: "path" steers along
        the shortest free BEV path toward a point 3 m along the intent (the free-path
        fallback's planner and steer point), planned over the floor memory too; "open" (and
        "path" where no such path exists) toward the most open direction in view (free for up
        to 2 m within +-60 deg, of equals the first from the right; +-30 deg once under way);
        "intent" toward the direction free for 1 m (or the most open, if shorter) nearest the
        intent.
        Turns and progress are integrated from the last command sent over the time since the
        waypoints it answered (`_last_stamp`, which `_control` moves on after this; a step
        that stopped sent (0, 0), so the interval it leaves uncounted adds nothing).
        Where no direction is free for `min_distance`, `ref` stands: before the escape has
        moved the robot it waits for a free one (the turn goes on), after that it ends."""
        v_prev, w_prev = self._previous
        dt = 0.0 if self._last_stamp is None else max(0.0, wp.stamp - self._last_stamp)
        self._moved += v_prev * dt
        if v_prev < 0.05:
            self._turned += abs(w_prev) * dt
        if self._escape_left > 0.0:
            self._escape_left -= v_prev * dt
        elif self._moved >= self.cfg.escape_m:
            self._moved = self._turned = 0.0
        if self._escape_left <= 0.0 and self._turned >= 2.0 * np.pi * self.cfg.escape_turns:
            self._escape_left, self._moved, self._turned = self.cfg.escape_m, 0.0, 0.0
        if self._escape_left <= 0.0:
            return ref
        intent = self._intent_bearing(wp)
        if self.cfg.escape_toward == "path" and intent is not None:
            found = follow_path(self._planning_bev(), intent, self.refine_params, "escape")
            if found is not None:
                return found
        span = 30.0 if self._escape_left < self.cfg.escape_m else 60.0
        angles = np.radians(np.arange(-span, span + 1e-9, 5.0))
        dists = free_distance(self.bev, angles, 2.0)
        k = int(np.argmax(dists))
        if dists[k] < self.refine_params.min_distance:
            # Nothing open in view. Not yet under way: the escape waits while the turn goes
            # on and starts once something is open (given up here, it came back a full turn
            # later at the same heading, facing the same wall, for good). Under way: it ends.
            if self._escape_left < self.cfg.escape_m or not self.cfg.escape_wait:
                self._escape_left = 0.0
            return ref
        if self.cfg.escape_toward == "intent" and intent is not None:
            room = dists >= min(1.0, float(dists[k]))
            off = np.abs(np.arctan2(np.sin(angles - intent), np.cos(angles - intent)))
            k = int(np.flatnonzero(room)[np.argmin(off[room])])
        a, d = float(angles[k]), float(min(dists[k], 1.0))
        turn = abs(a) > np.radians(self.refine_params.drive_deg)
        return Refinement((d * np.cos(a), d * np.sin(a)), True, False, turn, "escape")

    def _planning_bev(self) -> Bev:
        """The grid the path escape plans on: the current one, with what it does not see
        filled from the floor memory (when on)."""
        if self.floor is None or self._pose is None:
            return self.bev
        free, obstacles = self.floor.recall(self._pose, self._pose_stamp)
        return self.builder.filled(self.bev, free, obstacles)

    @staticmethod
    def _intent_bearing(wp: Waypoints) -> float | None:
        """The intent's robot-frame bearing, or None when the message carries none."""
        ix, iy = wp.intent
        return math.atan2(iy, ix) if ix * ix + iy * iy >= 0.25 else None

    def _toward(self, wp: Waypoints) -> float | None:
        """The direction the free-path fallback heads for: the intent's when so configured
        and the message carries one, else the waypoint's own (None)."""
        return self._intent_bearing(wp) if self.cfg.path_toward == "intent" else None

    def _unrefined(self, wp: Waypoints, raw: tuple[float, float]) -> VelocityCommand:
        """The no-BEV ablation: the control law on the raw waypoint; only the watchdog and
        the base's own contact stop the robot."""
        v, w = self._control(wp, raw, raw[0] <= 0.0)
        self._previous = (v, w)
        self.reasons["unrefined"] += 1
        return VelocityCommand(
            **wp.header(),
            v=v,
            w=w,
            raw_waypoint=raw,
            refined_waypoint=raw,
            refined=False,
            stopped=False,
            reason="unrefined",
            bev=self._bev_image(),
        )

    def _control(
        self, wp: Waypoints, waypoint: tuple[float, float], turn_in_place: bool
    ) -> tuple[float, float]:
        """The control law, told whether the turn under way may still be kept: not after a
        full turn on the spot (measured from the frame stamps the waypoints carry)."""
        v_prev, w_prev = self._previous
        if self._last_stamp is not None and v_prev == 0.0:
            self._spun += abs(w_prev) * max(0.0, wp.stamp - self._last_stamp)
        else:
            self._spun = 0.0
        self._last_stamp = wp.stamp
        keep = self._spun < 2.0 * np.pi
        if not keep:
            self._spun = 0.0  # a fresh choice of side, then the turn is kept again
        return control_law(waypoint, self._previous, self.limits, turn_in_place, keep_turn=keep)

    def _stop(
        self, reason: str, now: float, raw: tuple[float, float] = (0.0, 0.0)
    ) -> VelocityCommand:
        # A stop is a fresh decision: stamped now so no consumer drops it as stale.
        self._previous = (0.0, 0.0)
        self.reasons[reason] += 1
        seq = self._waypoints.seq if self._waypoints is not None else 0
        return VelocityCommand(
            robot_id=self.cfg.bus.robot_id,
            seq=seq,
            stamp=now,
            v=0.0,
            w=0.0,
            raw_waypoint=raw,
            refined_waypoint=(0.0, 0.0),
            refined=False,
            stopped=True,
            reason=reason,
            bev=self._bev_image(),
        )

    def _bev_image(self) -> np.ndarray | None:
        """Downsampled state grid (max-pooled, so thin obstacles survive) or None."""
        if not self.cfg.publish_bev or self.bev is None:
            return None
        k = self.cfg.bev_downsample
        s = self.bev.state
        h, w = s.shape[0] // k * k, s.shape[1] // k * k
        return np.ascontiguousarray(s[:h, :w].reshape(h // k, k, w // k, k).max(axis=(1, 3)))
