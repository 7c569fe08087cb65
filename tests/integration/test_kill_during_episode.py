"""kill -9 each service in turn during a real-time episode, as a crash would: the base holds
still within 300 ms (safety watches its upstream services' liveliness tokens, the simulated
base watches safety's), the supervisor brings the service back within 12 s, and the episode
goes on to its goal. 12 s is a loose bound: on a slow machine of this kind the controller's
restart (Python, torch, loading and freezing its network) took 7 s, the others about 2 s."""

from __future__ import annotations

import os
import signal
import time

import pytest

from evaluation import methods
from evaluation.session import StackSession
from evaluation.stack import StackOptions, imitate_map, service_configs
from services.sim.config import SimServiceConfig
from shared import keys
from shared.messages import SimReset
from shared.procs import wait_until
from tests.integration.support import Truths

SEED = 100001  # an imitate episode of about 17 s of robot time: room for four kills
KILLED = ("perception", "planner", "controller", "safety")
STOP_S = 0.3
BACK_S = 12.0


def _wait(pred, timeout: float, what: str, log) -> object:
    try:
        return wait_until(pred, timeout, what)
    except TimeoutError as e:
        raise AssertionError(f"{e}; log tail:\n{log.read_text()[-3000:]}") from e


@pytest.mark.timeout(400)
def test_kill_each_service_during_an_episode(tmp_path):
    ep, map_path = imitate_map(SEED, tmp_path / "maps")
    cfgs = service_configs(
        methods.get("intentreact"), map_path, ep.goal_object, StackOptions(), lockstep=False
    )
    cfgs["sim"] = SimServiceConfig(
        mode="realtime", scene_version=1, scene_seed=SEED, task="imitate", max_steps=3000
    )
    log = tmp_path / "services.log"
    truths = Truths()
    figures = {}
    with StackSession(cfgs, log, startup_timeout_s=120, restart=True) as stack:
        stack.subscribe(keys.SIM_TRUTH, truths.on)
        time.sleep(0.3)
        stack.reset(SimReset(scene_seed=SEED, task="imitate", episode_index=0))
        t_reset = time.time()
        for service in KILLED:
            t0 = time.time()
            _wait(
                lambda t0=t0: any(abs(t.v) > 0.05 for t in truths.after(t0)),
                60,
                f"the robot driving before {service} is killed",
                log,
            )
            assert not any(t.done for t in truths.after(t_reset)), "episode ended too early"
            pid = stack.pid(service)
            t_kill = time.time()
            os.kill(pid, signal.SIGKILL)
            stopped = _wait(
                lambda t_kill=t_kill: next(
                    (t for t in truths.after(t_kill) if t.v == 0.0 and t.w == 0.0), None
                ),
                10,
                f"the base stopped after kill -9 {service}",
                log,
            )
            back = _wait(
                lambda service=service, pid=pid: (
                    service in stack.alive() and stack.pid(service) != pid
                ),
                15,
                f"{service} restarted",
                log,
            )
            t_back = time.time()
            assert back
            figures[service] = (stopped.stamp - t_kill, t_back - t_kill)
            # from the stop until the service's token was back, the base held still
            gone = [t for t in truths.after(stopped.stamp) if t.stamp < t_back - 0.05]
            assert gone and all(t.v == 0.0 and t.w == 0.0 for t in gone), service
        print({k: (round(a, 3), round(b, 2)) for k, (a, b) in figures.items()})
        done = _wait(
            lambda: next((t for t in truths.after(t_reset) if t.done), None),
            120,
            "the episode to end after the last restart",
            log,
        )
    assert done.success, done
    for service, (stop_s, back_s) in figures.items():
        assert stop_s <= STOP_S, f"{service}: base still moving {stop_s:.3f} s after the kill"
        assert back_s <= BACK_S, f"{service}: back after {back_s:.2f} s"
