"""The one owner of every Zenoh key expression. Logic speaks key *suffixes*; the bus adds
the per-robot prefix `intentreact/<robot_id>/`."""

from __future__ import annotations

import re

ROOT = "intentreact"

FRAME = "camera/frame"
OBJECTS = "perception/objects"
GUIDANCE = "planner/guidance"
INTENT_SELECT = "intent/select"
WAYPOINTS = "controller/waypoints"
CMD = "safety/cmd"
GOAL = "goal"
SIM_TRUTH = "sim/truth"
SIM_RESET = "sim/reset"
ODOM = "base/odom"  # the base's measured motion (a robot's driver, or IR_SIM_ODOMETRY)
TELEOP = "teleop/cmd"  # operator (v, w) from `intentreact teleop`; safety clamps and checks it

HEALTH_ALL = "health/*"
STATS_ALL = "stats/*"
INTENT_ALL = "intent/*"

INTENT_SOURCES = ("planner", "goal", "operator", "none")
_NAME = re.compile(r"^[A-Za-z0-9_\-]+$")


def _checked(kind: str, name: str) -> str:
    if not _NAME.match(name):
        raise ValueError(
            f"{kind} name {name!r} must be letters, digits, '_' or '-' (no '/', '*', '$')"
        )
    return name


def intent(source: str) -> str:
    """Key suffix of one intent source, e.g. intent('operator') -> 'intent/operator'."""
    return f"intent/{_checked('intent source', source)}"


def health(service: str) -> str:
    return f"health/{_checked('service', service)}"


def stats(service: str) -> str:
    return f"stats/{_checked('service', service)}"


def prefix(robot_id: str) -> str:
    return f"{ROOT}/{_checked('robot id', robot_id)}"


def full(robot_id: str, suffix: str) -> str:
    """Full key expression for one robot: full('r1', FRAME) -> 'intentreact/r1/camera/frame'."""
    return f"{prefix(robot_id)}/{suffix}"


def fleet(suffix: str) -> str:
    """`suffix` for every robot on the router: fleet('health/*') -> 'intentreact/*/health/*'."""
    return f"{ROOT}/*/{suffix}"


def split(key: str) -> tuple[str, str]:
    """(robot id, suffix) of a full key; raises ValueError for a key outside ROOT."""
    root, _, rest = key.partition("/")
    robot_id, _, suffix = rest.partition("/")
    if root != ROOT or not robot_id or not suffix:
        raise ValueError(f"key {key!r} is not {ROOT}/<robot_id>/<suffix>")
    return robot_id, suffix


def suffix_of(robot_id: str, key: str) -> str:
    """Inverse of `full`; raises ValueError for a key of another robot."""
    p = prefix(robot_id) + "/"
    if not key.startswith(p):
        raise ValueError(f"key {key!r} is not under {p!r}")
    return key[len(p) :]
