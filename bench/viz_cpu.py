"""CPU use of the viz service at the camera rate: the service as its own process on an
embedded router, fed 10 Hz synthetic 320x240 frames with guidance, waypoints, a command
with its BEV and the simulator's truth; CPU time of the process read from /proc over a
steady window. Two cases: a Foxglove viewer subscribed to every channel while an MCAP file
records (the heaviest), and nobody watching (topics nobody takes are not drawn).

    .venv/bin/python bench/viz_cpu.py [--seconds 20] [--case viewer|idle|both]

Target: <= 15 % of one core at 10 Hz.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from services.viz import synthetic as syn  # noqa: E402
from services.viz.logic import TOPICS  # noqa: E402
from shared import keys  # noqa: E402
from shared.messages import SimTruth  # noqa: E402
from shared.procs import Cluster, free_port, wait_until  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """utime + stime of one process (all its threads), from /proc/<pid>/stat."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


class Viewer(threading.Thread):
    """A Foxglove WebSocket client subscribed to every channel, counting what arrives."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.url, self.counts, self.done = url, Counter(), threading.Event()

    def run(self) -> None:
        asyncio.run(self._main())

    async def _main(self) -> None:
        import websockets

        async with websockets.connect(
            self.url, subprotocols=["foxglove.websocket.v1", "foxglove.sdk.v1"], proxy=None,
            max_size=None,
        ) as ws:  # fmt: skip
            topic_of: dict[int, str] = {}
            while not self.done.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.2)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes):
                    self.counts[topic_of[int.from_bytes(frame[1:5], "little")]] += 1
                    continue
                msg = json.loads(frame)
                if msg["op"] == "advertise":
                    subs = [{"id": c["id"], "channelId": c["id"]} for c in msg["channels"]]
                    topic_of.update({c["id"]: c["topic"] for c in msg["channels"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))


def run_case(case: str, seconds: float, warmup: float = 3.0) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="viz-cpu-"))
    map_path = str(syn.write_map(tmp / "m.irmap"))
    cluster = Cluster(robot_id=f"bench{os.getpid()}")
    cluster.start_router()
    port = free_port()
    env = {"IR_VIZ_PORT": str(port), "IR_VIZ_MAP_PATH": map_path}
    if case == "viewer":
        env["IR_VIZ_MCAP_PATH"] = str(tmp / "run.mcap")
    viz = cluster.start("viz", "services.viz", env)
    viewer = None
    try:
        with cluster.bus() as bus:
            wait_until(lambda: bus.alive(keys.health("viz")), 60, "viz liveliness")
            if case == "viewer":
                viewer = Viewer(f"ws://127.0.0.1:{port}")
                viewer.start()
            rid, seq, t_next = bus.robot_id, 0, time.monotonic()
            bus.publish(keys.GOAL, syn.goal(time.time(), map_path, rid))
            start = time.monotonic()
            t_cpu0 = t_wall0 = None
            while time.monotonic() - start < warmup + seconds:
                seq += 1
                t = time.time()
                pose = (0.02 * seq, 0.0, 0.0)
                bus.publish(keys.FRAME, syn.frame(seq, t, pose, rid))
                bus.publish(keys.GUIDANCE, syn.guidance(seq, t, rid, subgoal=seq % 3))
                bus.publish(keys.WAYPOINTS, syn.waypoints(seq, t, rid))
                bus.publish(keys.CMD, syn.command(seq, t, rid))
                bus.publish(keys.SIM_TRUTH, SimTruth(robot_id=rid, seq=seq, stamp=t, pose=pose))
                if t_cpu0 is None and time.monotonic() - start >= warmup:
                    t_cpu0, t_wall0, seq0 = cpu_seconds(viz.pid), time.monotonic(), seq
                t_next += 0.1
                time.sleep(max(0.0, t_next - time.monotonic()))
            cpu, wall = cpu_seconds(viz.pid) - t_cpu0, time.monotonic() - t_wall0
            frames = seq - seq0
    finally:
        if viewer is not None:
            viewer.done.set()
            viewer.join(3)
        cluster.close()
    row = {
        "case": case,
        "seconds": round(wall, 1),
        "frames": frames,
        "rate_hz": round(frames / wall, 2),
        "cpu_s": round(cpu, 2),
        "cpu_pct_of_one_core": round(100 * cpu / wall, 1),
        "cpu_ms_per_frame": round(1e3 * cpu / frames, 2),
    }
    if viewer is not None:
        row["viewer_msgs_per_s"] = round(sum(viewer.counts.values()) / (warmup + seconds), 1)
        row["viewer_topics"] = len(viewer.counts)
        row["viewer_counts"] = dict(viewer.counts)
        row["of_topics"] = len(TOPICS)
        mcap = tmp / "run.mcap"
        row["mcap_mb_per_min"] = round(mcap.stat().st_size / 1e6 / (warmup + seconds) * 60, 1)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--case", choices=("viewer", "idle", "both"), default="both")
    args = ap.parse_args()
    cases = ("viewer", "idle") if args.case == "both" else (args.case,)
    for case in cases:
        print(json.dumps(run_case(case, args.seconds)), flush=True)


if __name__ == "__main__":
    main()
