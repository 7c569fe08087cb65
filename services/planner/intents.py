"""Intent sources besides the planner: the operator's intent and frame handling.

Sources (shared.keys.INTENT_SOURCES): `planner` (2-hop, default), `goal` (direction to the goal
object), `operator` (a person or tool: robot-frame angle, or a world heading converted with the
current pose, with a time-to-live), `none`. The consumer (controller) follows the source
selected on intent/select and turns any Intent into a robot-frame angle with `robot_angle`."""

from __future__ import annotations

import math

from shared import keys
from shared.geometry import heading_world_to_robot, unit
from shared.messages import Intent, IntentSelect

FRAMES = ("robot", "world")


def operator_intent(
    deg: float,
    frame: str = "robot",
    ttl_s: float = 5.0,
    robot_id: str = "robot0",
    source: str = "operator",
) -> Intent:
    """An operator intent of `deg` degrees. Robot frame carries its (cos, sin) vector; a world
    heading carries none, since only the consumer knows the current pose."""
    if frame not in FRAMES:
        raise ValueError(f"frame {frame!r}: use one of {FRAMES}")
    if not (ttl_s > 0 and math.isfinite(ttl_s)):
        raise ValueError(f"ttl {ttl_s!r}: must be a positive number of seconds")
    angle = math.radians(deg)
    return Intent(
        robot_id=robot_id,
        source=source,
        angle=angle,
        frame=frame,
        ttl_s=ttl_s,
        vector=unit(angle) if frame == "robot" else None,
    )


def robot_angle(intent: Intent, pose: tuple[float, float, float]) -> float:
    """The intent as an angle in the robot frame at `pose` (world headings converted)."""
    return heading_world_to_robot(intent.angle, pose) if intent.frame == "world" else intent.angle


def select(source: str, robot_id: str = "robot0") -> IntentSelect:
    keys.intent(source)  # raises naming a source that cannot be a key
    return IntentSelect(robot_id=robot_id, source=source)
