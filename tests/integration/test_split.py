"""The robot/offboard split of deploy/robot.yml and deploy/offboard.yml on loopback: two
routers, linked over mutual TLS through a TCP relay this test can cut, every process
authenticated, access control on both routers. A real-time episode is started by an operator
on the offboard side; cutting the link stops the robot within 300 ms (safety loses the
controller's and planner's liveliness), restoring it lets the episode go on to its goal."""

from __future__ import annotations

import json
import socket
import sys
import threading
import time

import pytest

from evaluation import methods
from evaluation.stack import StackOptions, imitate_map, service_configs
from services.sim.config import SimServiceConfig
from shared import keys, security
from shared.bus import Bus, BusSettings
from shared.launcher import REPO, Launcher
from shared.messages import SimReset
from shared.procs import Proc, free_port, wait_until
from shared.service import config_env
from tests.integration.support import Truths

SEED = 100001
STOP_S = 0.3


class Relay:
    """A TCP relay standing in for the network between the hosts: `cut` drops every
    connection and refuses new ones until `restore`."""

    def __init__(self, upstream_port: int) -> None:
        self.upstream = ("127.0.0.1", upstream_port)
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        self.open = threading.Event()
        self.open.set()
        self.lock = threading.Lock()
        self.conns: list[socket.socket] = []
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            try:
                down, _ = self.server.accept()
            except OSError:
                return
            if not self.open.is_set():
                down.close()
                continue
            try:
                up = socket.create_connection(self.upstream, timeout=2)
            except OSError:
                down.close()
                continue
            with self.lock:
                self.conns += [down, up]
            for a, b in ((down, up), (up, down)):
                threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    @staticmethod
    def _pump(a: socket.socket, b: socket.socket) -> None:
        try:
            while data := a.recv(65536):
                b.sendall(data)
        except OSError:
            pass
        for s in (a, b):
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    def cut(self) -> None:
        self.open.clear()
        with self.lock:
            for s in self.conns:
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass
            self.conns.clear()

    def restore(self) -> None:
        self.open.set()

    def close(self) -> None:
        self.cut()
        self.server.close()


def _router(name: str, secrets, env: dict[str, str]) -> Proc:
    return Proc(
        name,
        [sys.executable, "-m", "shared.router"],
        {
            "IR_ROUTER_USERS_FILE": str(secrets / security.USERS_FILE),
            "IR_TLS_CA": str(secrets / security.CA_FILE),
            "IR_TLS_CERT": str(secrets / f"{name}.pem"),
            "IR_TLS_KEY": str(secrets / f"{name}.key"),
            **env,
        },
    )


def _session(secrets, port: int, user: str, robot_id: str) -> Bus:
    return Bus(
        BusSettings(
            connect=[f"tcp/127.0.0.1:{port}"],
            robot_id=robot_id,
            connect_timeout_ms=20000,
            **security.login(secrets, user),
        )
    )


@pytest.mark.timeout(400)
def test_robot_and_offboard_hosts_over_a_tls_link(tmp_path):
    secrets = tmp_path / "secrets"
    security.make_credentials(secrets)
    security.make_certs(secrets, ["robot", "offboard"])
    ep, map_path = imitate_map(SEED, tmp_path / "maps")
    cfgs = service_configs(
        methods.get("intentreact"), map_path, ep.goal_object, StackOptions(), lockstep=False
    )
    cfgs["sim"] = SimServiceConfig(
        mode="realtime", scene_version=1, scene_seed=SEED, task="imitate", max_steps=3000
    )
    robot_id = "split0"
    env = {"IR_ROBOT_ID": robot_id, "IR_SECRETS_DIR": str(secrets)}
    for cfg in cfgs.values():
        env.update(config_env(cfg))
    robot_port, link_port, offboard_port = free_port(), free_port(), free_port()
    procs, launchers, sessions = [], [], []
    relay = Relay(link_port)
    log = tmp_path / "services.log"
    try:
        procs.append(
            _router(
                "robot",
                secrets,
                {
                    "IR_LISTEN": json.dumps(
                        [f"tcp/127.0.0.1:{robot_port}", f"tls/127.0.0.1:{link_port}"]
                    ),
                    "IR_TLS_MTLS": "true",
                    "IR_ROUTER_LINK_PEERS": '["offboard"]',
                    "IR_ROUTER_LOCAL_SERVICES": '["sim", "camera", "perception", "safety"]',
                },
            )
        )
        procs.append(
            _router(
                "offboard",
                secrets,
                {
                    "IR_LISTEN": json.dumps([f"tcp/127.0.0.1:{offboard_port}"]),
                    "IR_ROUTER_CONNECT": json.dumps([f"tls/127.0.0.1:{relay.port}"]),
                    "IR_TLS_MTLS": "true",
                    "IR_ROUTER_LINK_PEERS": '["robot"]',
                    "IR_ROUTER_LOCAL_SERVICES": '["planner", "controller"]',
                    **security.login_env(secrets, "offboard"),
                },
            )
        )
        for port, compose, profiles in (
            (robot_port, "robot.yml", ("sim",)),
            (offboard_port, "offboard.yml", ()),
        ):
            launcher = Launcher(
                port=port,
                profiles=profiles,
                env=env,
                with_router=False,
                log_path=log,
                compose=REPO / "deploy" / compose,
            )
            launcher.start()
            launchers.append(launcher)
        robot = _session(secrets, robot_port, "viz", robot_id)  # watches on the robot side
        operator = _session(secrets, offboard_port, "operator", robot_id)
        sessions += [robot, operator]
        everyone = {f"health/{s}" for s in ("perception", "planner", "controller", "safety", "sim")}

        def all_up() -> bool:
            return everyone <= set(robot.alive(keys.HEALTH_ALL, timeout=0.5))

        wait_until(all_up, 120, "every service, seen from the robot across the link", 0.2)
        truths = Truths()
        handle = robot.subscribe(keys.SIM_TRUTH, truths.on)
        time.sleep(0.3)
        operator.publish(keys.SIM_RESET, SimReset(scene_seed=SEED, task="imitate", episode_index=0))
        t_reset = time.time()
        wait_until(
            lambda: any(abs(t.v) > 0.05 for t in truths.after(t_reset)), 60, "the robot driving"
        )
        t_cut = time.time()
        relay.cut()
        stopped = wait_until(
            lambda: next((t for t in truths.after(t_cut) if t.v == 0.0 and t.w == 0.0), None),
            10,
            "the base stopped after the link was cut",
        )
        time.sleep(1.5)
        t_restore = time.time()
        held = [t for t in truths.after(stopped.stamp) if t.stamp < t_restore]
        relay.restore()
        wait_until(
            lambda: any(abs(t.v) > 0.05 for t in truths.after(t_restore)),
            60,
            "the robot driving again after the link came back",
        )
        t_back = time.time()
        done = wait_until(
            lambda: next((t for t in truths.after(t_reset) if t.done), None),
            120,
            "the episode to end",
            0.1,
        )
        handle.undeclare()
        print(
            f"stop {stopped.stamp - t_cut:.3f} s after the cut; moving again "
            f"{t_back - t_restore:.2f} s after the restore"
        )
    except BaseException:
        print(log.read_text()[-4000:] if log.exists() else "")
        for p in procs:
            print(f"----- {p.name} -----\n{p.log()[-2000:]}")
        raise
    finally:
        for s in sessions:
            s.close()
        for launcher in launchers:
            launcher.stop()
        for p in procs:
            p.stop()
        relay.close()
    assert held and all(t.v == 0.0 and t.w == 0.0 for t in held), "moved while the link was cut"
    assert stopped.stamp - t_cut <= STOP_S, (
        f"still moving {stopped.stamp - t_cut:.3f} s after the cut"
    )
    assert done.success, done
