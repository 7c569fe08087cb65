"""Soak: real-time episodes back to back while a random service is killed -9 every 30 s.
Prints per service the injected kills, the restarts and any crash that was not injected, and
its resident memory after warm-up against the end of each process's life; per episode
whether it reached its goal or, if not, the navigation reason (time out at d metres from the
goal, collisions) or a stack failure (no truth for 30 s).

    .venv/bin/python bench/soak.py [--minutes 10] [--kill-every 30]          # processes
    .venv/bin/python bench/soak.py --containers [--minutes 10]               # podman stack

The processes backend is `intentreact up`'s supervisor (StackSession with restart); the
containers backend is the compose stack of scripts/containers.sh with its restart policy
(rootful podman: a container's main process is a host process, so memory is read the same
way, from /proc).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from shared import codec, keys  # noqa: E402
from shared.messages import SimReset, SimTruth  # noqa: E402

KILLED = ("perception", "planner", "controller", "safety")
SERVICES = (*KILLED, "sim")
STALL_S = 30.0
WARMUP_S = 30.0  # a process's memory is judged from this age on
MIN_LIFE_S = 90.0  # and only for processes that lived at least this long


def rss_kb(pid: int) -> tuple[int, int] | None:
    """(resident kB, of it shared memory kB): a receiver maps its senders' shared-memory
    pools, which fill up to their size as it reads chunks from them; the rest is the
    process's own memory, where a leak would show."""
    try:
        fields = dict(
            line.split(":", 1) for line in Path(f"/proc/{pid}/status").read_text().splitlines()
        )
        return int(fields["VmRSS"].split()[0]), int(fields["RssShmem"].split()[0])
    except (OSError, KeyError, ValueError):
        return None


class Backend:
    """Where the stack runs: `pid(service)` of its main process, `restarts(service)`, `bus`."""

    def pid(self, service: str) -> int | None:
        raise NotImplementedError

    def kill(self, service: str) -> None:
        pid = self.pid(service)
        if pid:
            os.kill(pid, signal.SIGKILL)


class Processes(Backend):
    """The services as supervised processes on an embedded router."""

    def __init__(self, seed: int, work: Path, max_steps: int) -> None:
        from evaluation import methods
        from evaluation.session import StackSession
        from evaluation.stack import StackOptions, imitate_map, service_configs
        from services.sim.config import SimServiceConfig

        ep, map_path = imitate_map(seed, work / "maps")
        cfgs = service_configs(
            methods.get("intentreact"), map_path, ep.goal_object, StackOptions(), lockstep=False
        )
        cfgs["sim"] = SimServiceConfig(
            mode="realtime", scene_seed=seed, task="imitate", max_steps=max_steps, scene_version=1
        )
        self.session = StackSession(
            cfgs, work / "services.log", startup_timeout_s=180, restart=True
        )

    def __enter__(self):
        self.session.__enter__()
        self.bus = self.session.bus
        return self

    def __exit__(self, *exc) -> None:
        self.session.__exit__(*exc)

    def pid(self, service: str) -> int | None:
        return self.session.launcher.status()[service]["pid"]

    def restarts(self, service: str) -> int:
        return self.session.launcher.status()[service]["restarts"]


class Containers(Backend):
    """The compose stack of scripts/containers.sh (images must be built)."""

    SCRIPT = REPO / "scripts" / "containers.sh"

    def __init__(self, seed: int, work: Path, max_steps: int) -> None:
        import shutil

        import yaml

        from evaluation.stack import imitate_map

        ep, map_path = imitate_map(seed, work / "maps")
        data = work / "data"
        data.mkdir(parents=True, exist_ok=True)
        shutil.copy(map_path, data / "map.irmap")
        mount = {"volumes": [f"{data.resolve()}:/app/data"]}
        env = {"IR_PLANNER_GOAL_OBJECT": str(ep.goal_object)}
        sim_env = {"IR_SIM_SCENE_SEED": str(seed), "IR_SIM_MAX_STEPS": str(max_steps)}
        doc = {
            "services": {
                "perception": mount,
                "planner": {**mount, "environment": env},
                "sim": {"environment": sim_env},
            }
        }
        self.override = (work / "compose.soak.yml").resolve()
        self.override.write_text(yaml.safe_dump(doc))

    def sh(self, *args: str, timeout: float = 300) -> str:
        r = subprocess.run(
            [str(self.SCRIPT), *args], capture_output=True, text=True, timeout=timeout, cwd=REPO
        )
        if r.returncode != 0:
            raise RuntimeError(f"containers.sh {' '.join(args)}: {r.stderr[-2000:]}")
        return r.stdout

    def __enter__(self):
        from shared.bus import Bus, BusSettings
        from shared.procs import wait_until

        self.sh("compose", "-f", str(self.override), "--profile", "sim", "up", "-d", "--no-build")
        self.bus = Bus(
            BusSettings(connect=["tcp/127.0.0.1:7447"], robot_id="robot0", connect_timeout_ms=60000)
        )
        want = {keys.health(s) for s in SERVICES}
        wait_until(lambda: want <= set(self.bus.alive(keys.HEALTH_ALL)), 300, "every token")
        return self

    def __exit__(self, *exc) -> None:
        self.bus.close()
        self.sh("down", timeout=300)

    def _inspect(self, service: str, fmt: str) -> str:
        return self.sh("podman", "inspect", "-f", fmt, f"intentreact_{service}_1").strip()

    def pid(self, service: str) -> int | None:
        pid = int(self._inspect(service, "{{.State.Pid}}") or 0)
        return pid or None

    def restarts(self, service: str) -> int:
        return int(self._inspect(service, "{{.RestartCount}}") or 0)


class Soak:
    def __init__(self, backend, minutes: float, kill_every: float, seed: int, rng_seed: int):
        self.b = backend
        self.minutes = minutes
        self.kill_every = kill_every
        self.seed = seed
        self.rng = random.Random(rng_seed)
        self.kills = dict.fromkeys(SERVICES, 0)
        self.memory: dict[tuple[str, int], list[tuple[float, int]]] = {}  # (svc, pid) -> samples
        self.truths: list[SimTruth] = []
        self.lock = threading.Lock()
        self.stop = threading.Event()

    def on_truth(self, _k: str, payload: bytes) -> None:
        t = codec.decode(payload, SimTruth)
        with self.lock:
            self.truths.append(t)

    def _sample(self) -> None:
        born: dict[tuple[str, int], float] = {}
        while not self.stop.wait(2.0):
            now = time.monotonic()
            for s in SERVICES:
                pid = self.b.pid(s)
                kb = rss_kb(pid) if pid else None
                if kb is None:
                    continue
                born.setdefault((s, pid), now)
                self.memory.setdefault((s, pid), []).append((now - born[(s, pid)], *kb))

    def _killer(self) -> None:
        while not self.stop.wait(self.kill_every):
            s = self.rng.choice(KILLED)
            self.kills[s] += 1
            self.b.kill(s)
            print(f"soak: kill -9 {s} ({self.kills[s]})", flush=True)

    def _episode(self, index: int) -> dict:
        with self.lock:
            self.truths.clear()
        t0 = time.time()
        self.b.bus.publish(keys.SIM_RESET, SimReset(scene_seed=self.seed, task="imitate"))
        last_seen = time.monotonic()
        seen = 0
        while True:
            time.sleep(0.2)
            with self.lock:
                mine = [t for t in self.truths if t.stamp >= t0]
            if len(mine) > seen:
                seen, last_seen = len(mine), time.monotonic()
            done = next((t for t in mine if t.done), None)
            if done is not None:
                if done.success:
                    reason = "goal reached"
                elif done.collisions:
                    reason = f"navigation: {done.collisions} collisions, {done.geodesic_to_goal:.1f} m left"
                else:
                    reason = f"navigation: out of steps {done.geodesic_to_goal:.1f} m from the goal"
                return {
                    "index": index,
                    "success": done.success,
                    "reason": reason,
                    "steps": done.step,
                    "seconds": round(time.time() - t0, 1),
                }
            if time.monotonic() - last_seen > STALL_S:
                return {"index": index, "success": False, "reason": "stack: no truth for 30 s"}

    def run(self) -> dict:
        handle = self.b.bus.subscribe(keys.SIM_TRUTH, self.on_truth)
        start_restarts = {s: self.b.restarts(s) for s in SERVICES}
        threads = [threading.Thread(target=f, daemon=True) for f in (self._sample, self._killer)]
        for t in threads:
            t.start()
        episodes = []
        deadline = time.monotonic() + self.minutes * 60
        while time.monotonic() < deadline:
            ep = self._episode(len(episodes))
            episodes.append(ep)
            print(f"soak: episode {ep['index']}: {ep['reason']}", flush=True)
        self.stop.set()
        for t in threads:
            t.join(10)
        time.sleep(6)  # let a restart that was just due happen before counting
        handle.undeclare()
        return self.report(episodes, start_restarts)

    def report(self, episodes: list[dict], start_restarts: dict[str, int]) -> dict:
        services = {}
        for s in SERVICES:
            restarts = self.b.restarts(s) - start_restarts[s]
            mine = [v for (svc, _pid), v in self.memory.items() if svc == s]
            growth, private = [], []
            for samples in mine:
                if samples[-1][0] < MIN_LIFE_S:
                    continue
                warm = next(x for x in samples if x[0] >= WARMUP_S)
                last = samples[-1]
                growth.append(last[1] / warm[1] - 1.0)
                private.append((last[1] - last[2]) / (warm[1] - warm[2]) - 1.0)
            services[s] = {
                "kills": self.kills[s],
                "restarts": restarts,
                "unexpected_crashes": max(0, restarts - self.kills[s]),
                "processes_judged": len(growth),
                "rss_growth_max": max(growth) if growth else None,
                "private_growth_max": max(private) if private else None,
                "rss_mb_last": max((v[-1][1] / 1024 for v in mine), default=None),
                "shm_mb_last": max((v[-1][2] / 1024 for v in mine), default=None),
            }
        stack_failures = [e for e in episodes if e["reason"].startswith("stack")]
        return {
            "minutes": self.minutes,
            "kill_every_s": self.kill_every,
            "episodes": len(episodes),
            "successes": sum(e["success"] for e in episodes),
            "stack_failures": len(stack_failures),
            "services": services,
            "episode_results": episodes,
            # per process: [age s, RSS kB, of it shared memory kB] every 2 s, to tell
            # warm-up from growth
            "memory_samples": {
                f"{svc}/{pid}": [[round(a, 1), kb, shm] for a, kb, shm in v]
                for (svc, pid), v in self.memory.items()
            },
        }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--kill-every", type=float, default=30.0, help="seconds between kills")
    ap.add_argument("--seed", type=int, default=100001, help="scene (an imitate episode)")
    ap.add_argument("--max-steps", type=int, default=600, help="per episode (10 Hz)")
    ap.add_argument("--containers", action="store_true", help="the podman compose stack")
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "soak")
    ap.add_argument("--rng", type=int, default=0, help="seed of the kill order")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    kind = Containers if a.containers else Processes
    # SIGTERM unwinds like Ctrl-C, so the stack this started is stopped with it
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    with kind(a.seed, a.out, a.max_steps) as backend:
        res = Soak(backend, a.minutes, a.kill_every, a.seed, a.rng).run()
    res["backend"] = "containers" if a.containers else "processes"
    print(
        f"\nsoak ({res['backend']}): {a.minutes:g} min, a random service killed every {a.kill_every:g} s"
    )
    print(
        f"{'service':<11} {'kills':>5} {'restarts':>8} {'crashes':>7} {'judged':>6} "
        f"{'rss growth':>10} {'own growth':>10} {'rss MB':>7} {'shm MB':>7}"
    )

    def pct(x: float | None) -> str:
        return "-" if x is None else f"{100 * x:+.1f}%"

    def mb(x: float | None) -> str:
        return "-" if x is None else f"{x:.0f}"

    for s, v in res["services"].items():
        print(
            f"{s:<11} {v['kills']:>5} {v['restarts']:>8} {v['unexpected_crashes']:>7} "
            f"{v['processes_judged']:>6} {pct(v['rss_growth_max']):>10} "
            f"{pct(v['private_growth_max']):>10} {mb(v['rss_mb_last']):>7} {mb(v['shm_mb_last']):>7}"
        )
    print(
        "own = resident memory less the senders' shared-memory pools it maps (those fill up "
        "to their size as chunks are read: bounded, not a leak)"
    )
    print(
        f"episodes: {res['episodes']}, reached the goal: {res['successes']}, stack failures: "
        f"{res['stack_failures']} (the rest failed for the navigation reason listed above)"
    )
    (a.out / "soak.json").write_text(json.dumps(res, indent=1))
    print(f"written {a.out / 'soak.json'}")


if __name__ == "__main__":
    main()
