"""SafetyLogic with plain calls: commands, flags, BEV image and the watchdog."""

from __future__ import annotations

import numpy as np
import pytest

from services.safety.config import SafetyConfig
from services.safety.logic import SafetyLogic
from services.safety.synthetic import Box, default_intrinsics, render_depth
from shared import keys
from shared.messages import CameraFrame, VelocityCommand, Waypoints

INTR = default_intrinsics()


def camera(boxes: list[Box], seq: int, stamp: float) -> CameraFrame:
    depth = render_depth(boxes, intrinsics=INTR)
    return CameraFrame(
        seq=seq,
        stamp=stamp,
        depth=depth,
        instances=np.zeros(depth.shape, np.int32),
        intrinsics=INTR,
        camera_height=0.4,
        pose=(0.0, 0.0, 0.0),
    )


def waypoints(
    x: float, y: float, seq: int, stamp: float, intent: tuple[float, float] = (1.0, 0.0)
) -> Waypoints:
    wp = np.zeros((10, 4), np.float32)
    wp[:, 0] = np.linspace(x / 10, x, 10)
    wp[:, 1] = np.linspace(y / 10, y, 10)
    wp[:, 2] = 1.0
    return Waypoints(seq=seq, stamp=stamp, waypoints=wp, intent=intent)


def only_cmd(out) -> VelocityCommand:
    assert len(out) == 1 and out[0][0] == keys.CMD
    return out[0][1]


# the controller's waypoint behind the robot turns it on the spot even with the intent ahead
TURN = {"behind_waypoint": "rotate"}


def test_free_waypoint_drives_with_raw_waypoint_unchanged() -> None:
    logic = SafetyLogic(SafetyConfig(smoothing=1.0))
    assert logic.handle(keys.FRAME, camera([], 1, 100.0), 100.0) == []
    cmd = only_cmd(logic.handle(keys.WAYPOINTS, waypoints(1.7, 0.2, 1, 100.0), 100.02))
    raw = (float(np.float32(1.7)), float(np.float32(0.2)))
    assert cmd.raw_waypoint == raw and cmd.refined_waypoint == raw
    assert not cmd.refined and not cmd.stopped and cmd.reason == "free"
    assert cmd.v == 0.5 and cmd.w == pytest.approx(np.arctan2(raw[1], raw[0]))
    assert cmd.seq == 1 and cmd.stamp == 100.0  # carries the frame's header
    assert cmd.bev is not None and cmd.bev.dtype == np.uint8 and cmd.bev.shape == (45, 60)


def test_wall_ahead_slows_and_flags_refined() -> None:
    logic = SafetyLogic(SafetyConfig(smoothing=1.0))
    logic.handle(keys.FRAME, camera([Box(1.0, 1.3, -5, 5)], 1, 0.0), 0.0)
    cmd = only_cmd(logic.handle(keys.WAYPOINTS, waypoints(2.0, 0.0, 1, 0.0), 0.01))
    assert cmd.refined and cmd.reason == "pulled_back"
    assert cmd.refined_waypoint[0] <= 1.0 - 0.18 and cmd.v == pytest.approx(
        min(cmd.refined_waypoint[0], 0.5)
    )


def test_watchdog_stale_inputs_stop_and_fresh_inputs_resume() -> None:
    cfg = SafetyConfig(waypoint_timeout_s=0.5, depth_timeout_s=0.3)
    logic = SafetyLogic(cfg)
    assert only_cmd(logic.tick(0.0)).reason == "stale_waypoints"  # nothing yet: stop
    logic.handle(keys.FRAME, camera([], 1, 0.0), 0.0)
    cmd = only_cmd(logic.handle(keys.WAYPOINTS, waypoints(1.0, 0.0, 1, 0.0), 0.0))
    assert not cmd.stopped and cmd.v > 0
    assert logic.tick(0.2) == []  # all fresh: the tick stays quiet
    # Depth stops arriving (waypoints keep coming): stop with the reason.
    cmd = only_cmd(logic.handle(keys.WAYPOINTS, waypoints(1.0, 0.0, 2, 0.35), 0.35))
    assert cmd.stopped and cmd.v == 0.0 and cmd.w == 0.0 and cmd.reason == "stale_depth"
    assert cmd.stamp == 0.35  # stop commands are stamped now, never dropped as stale
    assert only_cmd(logic.tick(0.4)).reason == "stale_depth"
    # Depth back: drives again (speed ramps from zero again).
    logic.handle(keys.FRAME, camera([], 3, 0.5), 0.5)
    cmd = only_cmd(logic.handle(keys.WAYPOINTS, waypoints(1.0, 0.0, 3, 0.5), 0.5))
    assert not cmd.stopped and 0 < cmd.v < 0.5
    # Waypoints stop: the tick stops the robot.
    assert only_cmd(logic.tick(1.01)).reason == "stale_waypoints"


def test_controller_liveliness_loss_stops_at_once_and_waits_for_it() -> None:
    logic = SafetyLogic()
    logic.handle(keys.FRAME, camera([], 1, 0.0), 0.0)
    logic.handle(keys.WAYPOINTS, waypoints(1.0, 0.0, 1, 0.0), 0.0)
    assert logic.on_health("viz", False, 0.05) == []  # not upstream of the wheels
    cmd = only_cmd(logic.on_health("controller", False, 0.05))
    assert cmd.stopped and cmd.reason == "controller_lost"
    # Late waypoints from the dead controller's queue do not move the robot.
    cmd = only_cmd(logic.handle(keys.WAYPOINTS, waypoints(1.0, 0.0, 2, 0.06), 0.06))
    assert cmd.stopped and cmd.reason == "controller_lost"
    assert logic.on_health("controller", True, 0.1) == []
    logic.handle(keys.FRAME, camera([], 3, 0.1), 0.1)
    cmd = only_cmd(logic.handle(keys.WAYPOINTS, waypoints(1.0, 0.0, 3, 0.1), 0.1))
    assert not cmd.stopped and cmd.v > 0
    assert logic.stats_extra()["reasons"]["controller_lost"] == 2


@pytest.mark.parametrize("service", ["planner", "perception"])
def test_any_upstream_liveliness_loss_stops_until_it_is_back(service) -> None:
    logic = SafetyLogic()
    logic.handle(keys.FRAME, camera([], 1, 0.0), 0.0)
    assert not only_cmd(logic.handle(keys.WAYPOINTS, waypoints(1.0, 0.0, 1, 0.0), 0.0)).stopped
    assert only_cmd(logic.on_health(service, False, 0.05)).reason == f"{service}_lost"
    # within the waypoint timeout, yet the tick keeps braking while the service is gone
    assert only_cmd(logic.tick(0.1)).reason == f"{service}_lost"
    logic.handle(keys.FRAME, camera([], 2, 0.1), 0.1)
    assert only_cmd(logic.handle(keys.WAYPOINTS, waypoints(1.0, 0.0, 2, 0.1), 0.1)).stopped
    assert logic.on_health(service, True, 0.15) == []
    logic.handle(keys.FRAME, camera([], 3, 0.2), 0.2)
    cmd = only_cmd(logic.handle(keys.WAYPOINTS, waypoints(1.0, 0.0, 3, 0.2), 0.2))
    assert not cmd.stopped and cmd.v > 0


def test_config_rejects_inconsistent_values() -> None:
    with pytest.raises(ValueError, match="blind_radius"):
        SafetyConfig(blind_radius=0.5, min_distance=0.4)
    for index in (10, -11):  # the controller sends 10 waypoints
        with pytest.raises(ValueError, match="waypoint_index"):
            SafetyConfig(waypoint_index=index)
    assert SafetyConfig(waypoint_index=-10).waypoint_index == -10


def test_config_reads_environment(monkeypatch) -> None:
    monkeypatch.setenv("IR_SAFETY_V_MAX", "0.3")
    assert SafetyConfig().v_max == 0.3
    monkeypatch.setenv("IR_SAFETY_REVERSE_DEG", "90")
    assert SafetyLogic(SafetyConfig()).limits.reverse_deg == 90.0  # reaches the control law
    monkeypatch.setenv("IR_SAFETY_REVERSE_DEG", "200")
    with pytest.raises(ValueError, match="reverse_deg"):
        SafetyConfig()


def test_refine_off_executes_the_raw_waypoint_even_into_a_wall() -> None:
    # the no-BEV ablation of the paper: the raw waypoint drives, only the base's contact stops it
    logic = SafetyLogic(SafetyConfig(smoothing=1.0, refine=False))
    logic.handle(keys.FRAME, camera([Box(1.0, 1.3, -5, 5)], 1, 0.0), 0.0)
    cmd = only_cmd(logic.handle(keys.WAYPOINTS, waypoints(2.0, 0.0, 1, 0.0), 0.01))
    assert cmd.reason == "unrefined" and not cmd.refined and not cmd.stopped
    assert cmd.refined_waypoint == (2.0, 0.0) and cmd.v == 0.5 and cmd.w == 0.0


def test_without_refinement_the_grid_can_be_skipped_and_the_commands_stay_the_same() -> None:
    # lock-step benchmark episodes of methods that do not refine build no grid: the commands
    # must be those of a logic that builds one, the watchdog must still see stale and missing
    # depth, and an operator (who needs the grid's arc check) is held still
    with pytest.raises(ValueError, match="build_bev=False needs refine=False"):
        SafetyConfig(build_bev=False)
    built = SafetyLogic(SafetyConfig(refine=False))
    skipped = SafetyLogic(SafetyConfig(refine=False, build_bev=False))
    rng = np.random.default_rng(0)
    for k in range(12):
        t = 0.25 * k
        boxes = [Box(0.6 + rng.random(), 1.0 + rng.random(), -5, 5)] if k % 3 else []
        x, y = rng.uniform(-1.0, 2.0), rng.uniform(-1.0, 1.0)
        pair = []
        for logic in (built, skipped):
            logic.handle(keys.FRAME, camera(boxes, k + 1, t), t)
            pair.append(only_cmd(logic.handle(keys.WAYPOINTS, waypoints(x, y, k + 1, t), t)))
        a, b = pair
        assert (a.v, a.w, a.reason, a.stopped) == (b.v, b.w, b.reason, b.stopped)
        assert a.bev is not None and b.bev is None
    assert skipped.bev is None and len(skipped.memory) == 0
    assert only_cmd(skipped.tick(3.0 + 1.0)).reason == "stale_waypoints"
    dark = camera([], 13, 5.0)
    dark.depth[:] = 0.0
    skipped.handle(keys.FRAME, dark, 5.0)
    cmd = only_cmd(skipped.handle(keys.WAYPOINTS, waypoints(1.0, 0.0, 13, 5.0), 5.0))
    assert cmd.stopped and cmd.reason == "no_depth"
    skipped.handle(keys.FRAME, camera([], 14, 5.25), 5.25)
    cmd = only_cmd(skipped.handle(keys.TELEOP, VelocityCommand(v=0.3, w=0.0), 5.25))
    assert cmd.stopped and cmd.reason == "no_grid"


def test_turn_kept_on_the_spot_ends_after_one_full_turn() -> None:
    # The first waypoint is behind-left, every later one behind-right: the robot keeps its
    # first turn (left) on the spot, but after a full turn of 2 pi the side is chosen
    # afresh, so a kept turn can never become an endless spin.
    logic = SafetyLogic(SafetyConfig(smoothing=1.0, **TURN))
    ws, dt = [], 0.25
    for i in range(40):
        t = i * dt
        logic.handle(keys.FRAME, camera([], i, t), t)
        y = 1.0 if i == 0 else -1.0
        cmd = only_cmd(logic.handle(keys.WAYPOINTS, waypoints(-1.0, y, i, t), t + 0.01))
        ws.append(cmd.w)
    first_right = next(i for i, w in enumerate(ws) if w < 0)
    assert all(w == 1.0 for w in ws[:first_right])  # the left turn was kept...
    assert 2 * np.pi <= first_right * dt * 1.0 < 2 * np.pi + 2 * dt  # ...for one full turn


def test_waypoints_that_overtake_their_frame_wait_for_it() -> None:
    """Deciding on the previous frame's BEV would make a distributed run depend on
    scheduling: the command comes when the waypoints' own frame lands, and equals the one
    decided in the usual order."""
    wall = [Box(1.0, 1.3, -5, 5)]
    usual = SafetyLogic(SafetyConfig(smoothing=1.0))
    usual.handle(keys.FRAME, camera([], 1, 0.0), 0.0)
    usual.handle(keys.FRAME, camera(wall, 2, 0.1), 0.1)
    want = only_cmd(usual.handle(keys.WAYPOINTS, waypoints(2.0, 0.0, 2, 0.1), 0.11))
    late = SafetyLogic(SafetyConfig(smoothing=1.0))
    late.handle(keys.FRAME, camera([], 1, 0.0), 0.0)
    assert late.handle(keys.WAYPOINTS, waypoints(2.0, 0.0, 2, 0.1), 0.1) == []
    got = only_cmd(late.handle(keys.FRAME, camera(wall, 2, 0.1), 0.11))
    assert got.reason == want.reason == "pulled_back"
    assert (got.v, got.w, got.refined_waypoint) == (want.v, want.w, want.refined_waypoint)
    assert late.stats_extra()["waited_for_frame"] == 1


def test_teleop_goes_through_the_limits_the_arc_check_and_the_watchdog() -> None:
    logic = SafetyLogic(SafetyConfig(teleop_timeout_s=0.5))
    logic.handle(keys.FRAME, camera([], 1, 0.0), 0.0)
    cmd = only_cmd(logic.handle(keys.TELEOP, VelocityCommand(v=3.0, w=-5.0), 0.0))
    assert (cmd.v, cmd.w, cmd.reason, cmd.stopped) == (0.5, -1.0, "teleop", False)  # clamped
    assert only_cmd(logic.handle(keys.TELEOP, VelocityCommand(v=-0.3, w=0.0), 0.1)).v == 0.0
    assert logic.tick(0.2) == []  # fresh operator command, fresh depth: quiet
    # controller waypoints wait while the operator drives
    assert logic.handle(keys.WAYPOINTS, waypoints(1.0, 0.0, 1, 0.2), 0.2) == []
    logic.handle(keys.FRAME, camera([Box(0.5, 0.8, -5, 5)], 2, 0.3), 0.3)
    cmd = only_cmd(logic.handle(keys.TELEOP, VelocityCommand(v=0.5, w=0.0), 0.3))
    assert cmd.v < 0.5 and cmd.reason == "teleop+slowed"  # wall ahead
    assert only_cmd(logic.tick(0.9)).stopped  # the operator went quiet: stop


def test_waypoint_behind_with_the_intent_ahead_drives_toward_the_intent() -> None:
    """By default a waypoint behind the robot with the intent ahead is not turned to: the
    robot drives the free path toward the intent; with the intent behind it turns on the
    spot, as with behind_waypoint="rotate" whatever the intent."""
    logic = SafetyLogic(SafetyConfig())
    cmds = spin(logic, [], 12)
    assert {c.reason.split("+")[0] for c in cmds} == {"behind_path"}
    assert sum(0.25 * c.v for c in cmds) > 0.5 and cmds[-1].refined_waypoint[0] > 0.0
    back = spin(SafetyLogic(SafetyConfig()), [], 12, intent=(-1.0, -0.2))
    assert {c.reason for c in back} == {"rotate"} and all(c.v == 0.0 for c in back)
    turning = spin(SafetyLogic(SafetyConfig(**TURN)), [], 12)
    assert {c.reason for c in turning} == {"rotate"}


def test_an_intent_beside_the_robot_still_counts_as_ahead_up_to_120_deg() -> None:
    """The intent 110 deg to the left, the waypoint behind-left: by default the robot drives
    the free path toward the intent's side; with the range at 90 deg it turns on the spot."""
    side = (float(np.cos(np.radians(110.0))), float(np.sin(np.radians(110.0))))
    cmds = spin(SafetyLogic(SafetyConfig()), [], 12, intent=side)
    assert cmds[0].reason.split("+")[0] == "behind_path"
    assert sum(0.25 * c.v for c in cmds) > 0.3
    assert all(c.refined_waypoint[1] > 0.0 for c in cmds if c.reason.startswith("behind"))
    narrow = spin(SafetyLogic(SafetyConfig(behind_waypoint_deg=90.0)), [], 12, intent=side)
    assert {c.reason for c in narrow} == {"rotate"} and all(c.v == 0.0 for c in narrow)


def spin(
    logic: SafetyLogic,
    boxes: list[Box],
    steps: int,
    t0: int = 0,
    intent: tuple[float, float] = (1.0, 0.0),
) -> list[VelocityCommand]:
    """`steps` control steps of 0.25 s with the waypoint behind-left (the controller asks to
    turn round) and the same view each time: the robot turns on the spot."""
    out = []
    for k in range(t0, t0 + steps):
        t = 0.25 * k
        logic.handle(keys.FRAME, camera(boxes, k + 1, t), t)
        wp = waypoints(-1.0, 0.5, k + 1, t, intent)
        out.append(only_cmd(logic.handle(keys.WAYPOINTS, wp, t)))
    return out


def test_a_full_turn_on_the_spot_without_progress_triggers_the_escape() -> None:
    """One full turn (2 pi at w = 1 rad/s: 26 steps of 0.25 s) and no progress: the robot
    drives escape_m toward the most open direction in view, then the controller's waypoints
    are followed again; with escape_turns = 0 it keeps turning."""
    side = [Box(0.3, 3.0, -3.0, -0.6)]  # the right side blocked, ahead and left open
    cmds = spin(SafetyLogic(SafetyConfig(**TURN)), side, 60)
    reasons = [c.reason.split("+")[0] for c in cmds]
    first = reasons.index("escape")
    assert 25 <= first <= 30 and set(reasons[:first]) == {"rotate"}
    escape = [c for c in cmds[first:] if c.reason.startswith("escape")]
    driven = sum(0.25 * c.v for c in escape)
    assert 0.9 <= driven <= 1.2  # escape_m = 1 m, then back to the controller's waypoints
    assert all(c.refined_waypoint[1] >= -0.6 for c in escape)  # never into the blocked side
    assert reasons[-1] == "rotate"
    never = spin(SafetyLogic(SafetyConfig(escape_turns=0.0, **TURN)), side, 60)
    assert {c.reason for c in never} == {"rotate"}


@pytest.mark.parametrize(("toward", "side"), [("open", -1.0), ("intent", 1.0), ("path", 1.0)])
def test_the_escape_heads_where_it_is_told(toward: str, side: float) -> None:
    """Everything in view is open and the intent points 40 deg left: the most open direction
    is the first from the right, the other two head the intent's way."""
    intent = (float(np.cos(np.radians(40.0))), float(np.sin(np.radians(40.0))))
    cmds = spin(SafetyLogic(SafetyConfig(escape_toward=toward, **TURN)), [], 40, intent=intent)
    escape = [c for c in cmds if c.reason.startswith("escape")]
    assert escape, [c.reason for c in cmds]
    first = escape[0].refined_waypoint
    assert np.sign(first[1]) == side, first
    assert 0.3 <= np.hypot(*first) <= 1.05  # at most the escape's metre, and a real step
    if toward != "open":  # within 25 deg of the intent
        assert abs(np.degrees(np.arctan2(first[1], first[0])) - 40.0) <= 25.0, first


@pytest.mark.parametrize("toward", ["open", "intent", "path"])
def test_no_escape_where_nothing_is_open(toward: str) -> None:
    wall = [Box(0.3, 0.4, -5.0, 5.0)]  # a wall across the view, 0.3 m ahead
    cmds = spin(SafetyLogic(SafetyConfig(escape_toward=toward, **TURN)), wall, 40)
    assert not any(c.reason.startswith("escape") for c in cmds)
    assert all(c.v == 0.0 for c in cmds)


@pytest.mark.parametrize("wait", [True, False])
def test_an_escape_due_facing_a_wall_waits_for_an_open_view(wait: bool) -> None:
    """The escape falls due (one full turn, step 25-30) while a wall fills the view; the view
    opens at step 40. Waiting, it drives then; without the wait it gave up and came back only
    after another full turn."""
    wall = [Box(0.3, 0.4, -5.0, 5.0)]
    logic = SafetyLogic(SafetyConfig(escape_wait=wait, **TURN))
    cmds = spin(logic, wall, 40) + spin(logic, [], 40, t0=40)
    first = next(i for i, c in enumerate(cmds) if c.reason.startswith("escape"))
    assert first == 40 if wait else first >= 50, first


@pytest.mark.parametrize("memory_s", [0.0, 20.0])
def test_the_path_escape_plans_over_the_floor_it_saw_before(memory_s: float) -> None:
    """The robot saw open floor to its left, then faces a wall 0.3 m ahead with the intent to
    the left: nothing in view is open, so only the floor memory lets the escape head left."""
    logic = SafetyLogic(SafetyConfig(escape_memory_s=memory_s, **TURN))
    facing_left = camera([], 0, 0.0).model_copy(update={"pose": (0.0, 0.0, np.pi / 2)})
    logic.handle(keys.FRAME, facing_left, 0.0)
    wall = [Box(0.3, 0.4, -5.0, 5.0)]
    cmds = spin(logic, wall, 40, t0=1, intent=(0.0, 1.0))
    escape = [c for c in cmds if c.reason.startswith("escape")]
    if memory_s == 0.0:
        assert not escape and all(c.v == 0.0 for c in cmds)
    else:
        assert escape, [c.reason for c in cmds]
        assert escape[0].refined_waypoint[1] > 0.3 and escape[0].w > 0.0  # round to the left
        assert all(c.v == 0.0 for c in cmds)  # the wall is still ahead: it turns, never drives
    assert (logic.stats_extra()["floor_points"] > 0) == (memory_s > 0)


def test_the_controllers_heading_search_waypoint_turns_on_the_spot() -> None:
    from services.controller.logic import SEARCH_WAYPOINT

    logic = SafetyLogic(SafetyConfig(smoothing=1.0))
    logic.handle(keys.FRAME, camera([], 1, 0.0), 0.0)
    wp = Waypoints(seq=1, stamp=0.0, waypoints=np.tile(SEARCH_WAYPOINT, (10, 1)))
    cmd = only_cmd(logic.handle(keys.WAYPOINTS, wp, 0.01))
    assert cmd.v == 0.0 and cmd.w > 0.5 and not cmd.stopped  # left, without translating
