"""Typed configuration of the safety service (env prefix `IR_SAFETY_`)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator
from pydantic_settings import SettingsConfigDict

from shared.conventions import N_WAYPOINTS
from shared.service import ServiceConfig

ESCAPE_TURNS = 1.0  # the spin escape's default trigger: one full turn on the spot
ESCAPE_TOWARD = "path"  # where the spin escape heads by default (SafetyConfig.escape_toward)
ESCAPE_MEMORY_S = 20.0  # how long the path escape remembers seen floor (escape_memory_s)
# the refinement's free-path fallback by default (path_fallback), chosen on version-2 scenes
# with GT perception; the one before, which the lock-step stack keeps on version-1 scenes and
# with estimated perception (VLAD-PR; GT-PR runs without it)
PATH_FALLBACK = "blocked"
PATH_FALLBACK_BEFORE = "stuck"
BEHIND_WAYPOINT = "path"  # a waypoint behind the robot, by default (behind_waypoint)
# how far off straight ahead the intent may lie for it (behind_waypoint_deg), chosen on
# version-2 scenes; the range before, which the lock-step stack keeps on version-1 scenes and
# with estimated perception (not run with 120) and which rows naming no range were made at
BEHIND_WAYPOINT_DEG = 120.0
BEHIND_WAYPOINT_DEG_BEFORE = 90.0
ESCAPE_WAIT = True  # an escape due facing a wall waits for an open view, by default (escape_wait)
BehindWaypoint = Literal["rotate", "path"]
EscapeToward = Literal["open", "intent", "path"]


class SafetyConfig(ServiceConfig):
    """Every knob of BEV, refinement, control law and watchdog. Defaults fit the default
    robot (radius 0.18 m, camera 0.4 m, 320x240 at 120 deg) and the 0.2 m waypoint spacing."""

    model_config = SettingsConfigDict(env_prefix="IR_SAFETY_", extra="ignore")

    # BEV grid (robot frame): cells of `cell` m, `forward` ahead, `behind` back, +-`lateral`.
    cell: float = Field(0.05, gt=0)
    forward: float = Field(4.0, gt=0)
    behind: float = Field(0.5, ge=0)
    lateral: float = Field(3.0, gt=0)
    pixel_stride: int = Field(2, ge=1)  # use every n-th pixel row and column
    max_range: float = Field(4.5, gt=0)  # depth beyond this is ignored (noise, sky)
    floor_tol: float = Field(0.02, gt=0)  # |height| below this is floor (sim base clears 0.03 m)
    robot_height: float = Field(0.35, gt=0)  # sim base top is at 0.33 m
    height_margin: float = Field(0.1, ge=0)  # points above robot_height + margin pass overhead
    robot_radius: float = Field(0.18, gt=0)
    inflation_margin: float = Field(0.05, ge=0)  # extra clearance kept from obstacles
    blind_radius: float = Field(0.35, ge=0)  # unseen cells this close count as free
    memory_s: float = Field(2.0, ge=0)  # how long seen obstacles are remembered
    # where the memory's poses come from: the frame's pose (the simulator's truth) or
    # odometry integrated from the commands sent (estimated perception: frames carry no pose)
    pose_source: Literal["frame", "odometry"] = "frame"
    # odometry: the base's own measure of its motion (base/odom) wherever it comes with the
    # frames, the commands elsewhere; false: always the commands
    base_odometry: bool = True
    # refinement
    refine: bool = True  # False: execute the raw waypoint (the paper's no-BEV ablation)
    # without refinement the grid still stops teleoperation short of obstacles and is
    # published for operators; False skips it (lock-step benchmark episodes, where neither
    # happens; teleoperation then holds the robot still)
    build_bev: bool = True
    # which of the controller's waypoints is executed (0: the nearest, -1: the farthest)
    waypoint_index: int = Field(-1, ge=-N_WAYPOINTS, lt=N_WAYPOINTS)
    min_distance: float = Field(0.4, gt=0)  # shorter refined waypoints trigger the side search
    search_deg: float = Field(60.0, ge=0, le=180)
    search_step_deg: float = Field(5.0, gt=0)
    # the free BEV path toward the intent (`path_toward`), tried before the side search
    # ("blocked", the default: against "stuck" SR +1.1 [+0.0, +2.2], SPL +2.2 [+1.2, +3.2]
    # paired over 720 validation episodes, SR +0.0 [-1.2, +1.2], SPL +1.6 [+0.4, +2.7] over
    # 480 others, no contact; before the spin escape existed SR -3.3 [-6.2, -0.4] over 480)
    # or only where the robot would turn on the spot ("stuck": against "off" SPL +2.6 [+0.8,
    # +4.4] at SR +0.0 over 720); "off": the paper's refinement alone
    path_fallback: Literal["off", "stuck", "blocked"] = PATH_FALLBACK
    # nothing free in any direction: "stop" holds still until the view changes (the paper's
    # refinement); "turn" turns on the spot toward the intent instead
    trapped: Literal["stop", "turn"] = "stop"
    # a waypoint behind the robot while the intent lies within +-behind_waypoint_deg of
    # straight ahead: "path" drives the free BEV path toward the intent (the default: SR +6.1
    # [+4.0, +8.3], SPL +4.8 [+2.9, +6.7] paired over 720 fresh validation episodes),
    # "rotate" turns on the spot toward the waypoint (the paper's refinement)
    behind_waypoint: BehindWaypoint = BEHIND_WAYPOINT
    # 120 (the default) rather than 90: an intent beside the robot still leads it along the
    # free path toward that side (SR +2.6 [+1.4, +4.0], SPL +2.7 [+1.7, +3.8] paired over 720
    # fresh validation episodes, 22 gained, 3 lost; at 30 deg of intent noise SPL +9.1); 60:
    # SR -7.2 [-12.3, -2.9] over 138 of them; 180 ended 266 of them as 120 did
    behind_waypoint_deg: float = Field(BEHIND_WAYPOINT_DEG, ge=0, le=180)
    path_reach: float = Field(3.0, gt=0)  # its target: this far along the waypoint's direction
    # the fallback's target: along the intent where one is valid (else the waypoint's
    # direction), or always along the waypoint's direction
    path_toward: Literal["waypoint", "intent"] = "intent"
    # the spin escape: after `escape_turns` full turns on the spot without `escape_m` of
    # progress, drive `escape_m` away from there (0 turns: never)
    escape_turns: float = Field(ESCAPE_TURNS, ge=0)
    escape_m: float = Field(1.0, gt=0)
    # where it heads: along the free BEV path toward the intent ("path", the default: +14.6
    # SR, +12.7 SPL paired over 480 validation episodes against "open"), the most open
    # direction in view ("open", the first escape), or the open direction nearest the intent
    escape_toward: EscapeToward = ESCAPE_TOWARD
    # the path escape also plans over the floor and obstacles seen in the last this many
    # seconds (+3.7 SPL [+1.4, +6.0], SR +2.5 paired over 480 validation episodes against 0;
    # 0: only what the current frame and the obstacle memory show); the arc the base drives
    # is still checked against the current grid alone
    escape_memory_s: float = Field(ESCAPE_MEMORY_S, ge=0)
    # an escape due with nothing open in view waits, while the turn goes on, for a direction
    # that is (false: it gives up until the next full turn, which comes round to the same
    # heading and the same wall; 3 of 720 validation episodes end otherwise with the wait)
    escape_wait: bool = ESCAPE_WAIT
    # control law (ObjectReact's): w = clip(k_w atan2(dy, dx)), v = min(k_v dx, v_max)
    k_v: float = Field(1.0, gt=0)
    k_w: float = Field(1.0, gt=0)
    v_max: float = Field(0.5, gt=0)
    w_max: float = Field(1.0, gt=0)
    smoothing: float = Field(0.5, gt=0, le=1)  # weight of the new command; 1 = none
    # rotating on the spot, a request to turn back the other way by more than this keeps the
    # turn under way (no rocking between the open side and the controller's side); smaller
    # reversals are corrected. 90 instead: SR -1.2 [-2.9, +0.4], SPL -1.4 [-2.7, -0.2] paired
    # over 480 validation episodes (+6.2 / +4.0 on a 48-episode screen of them); on 720 fresh
    # validation episodes SR -0.7 [-2.2, +0.8], SPL -0.7 [-2.0, +0.6]
    reverse_deg: float = Field(45.0, ge=0, le=180)
    brake_horizon_s: float = Field(0.5, ge=0)  # the arc driven this long must be free
    # watchdog
    tick_hz: float = Field(20.0, gt=0)
    # a hung (not dead) upstream: stop this long after its last input, so the robot holds
    # still within 300 ms at the 20 Hz tick; a lost liveliness token stops it at once
    waypoint_timeout_s: float = Field(0.25, gt=0)
    depth_timeout_s: float = Field(0.25, gt=0)
    teleop_timeout_s: float = Field(0.5, gt=0)  # operator commands older than this: stop
    publish_bev: bool = True
    bev_downsample: int = Field(2, ge=1)

    @model_validator(mode="after")
    def _consistent(self) -> SafetyConfig:
        if self.blind_radius >= self.min_distance:
            raise ValueError(
                f"blind_radius={self.blind_radius} must be < min_distance={self.min_distance}: "
                "otherwise the assumed-free blind zone alone makes every direction feasible"
            )
        if not self.build_bev and self.refine:
            raise ValueError("build_bev=False needs refine=False: the refinement reads the grid")
        if self.floor_tol >= self.robot_height:
            raise ValueError(
                f"floor_tol={self.floor_tol} must be < robot_height={self.robot_height}"
            )
        return self
