"""The viz service as a real process on a router: synthetic frames, guidance, waypoints and
commands go in over Zenoh; a Foxglove WebSocket client subscribes to every advertised
channel and decodes one message of each; SIGINT stops it cleanly with the MCAP complete."""

from __future__ import annotations

import asyncio
import math
import threading
import time

from services.viz import synthetic as syn
from services.viz.logic import BEV_GRID, CAMERA, PATH, STATUS, TF, TOPICS
from shared import keys
from shared.procs import free_port, wait_until
from tests.viz.foxglove_client import collect
from tests.viz.mcap_read import read_mcap


class Stack:
    """Publishes one synthetic camera frame's worth of messages at 10 Hz while running."""

    def __init__(self, bus, map_path: str) -> None:
        self.bus, self.map_path = bus, map_path
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        rid, seq = self.bus.robot_id, 0
        self.bus.publish(keys.GOAL, syn.goal(time.time(), self.map_path, rid))
        while not self.stop.wait(0.1):
            seq += 1
            t = time.time()
            self.bus.publish(keys.FRAME, syn.frame(seq, t, (0.05 * seq, 0.0, 0.0), rid))
            self.bus.publish(keys.GUIDANCE, syn.guidance(seq, t, rid, subgoal=1))
            self.bus.publish(keys.WAYPOINTS, syn.waypoints(seq, t, rid))
            self.bus.publish(keys.CMD, syn.command(seq, t, rid))

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)


def test_viz_process_serves_every_channel_and_records_it(cluster, tmp_path):
    port, mcap = free_port(), tmp_path / "run.mcap"
    map_path = str(syn.write_map(tmp_path / "m.irmap"))
    viz = cluster.start(
        "viz",
        "services.viz",
        {"IR_VIZ_PORT": str(port), "IR_VIZ_MCAP_PATH": str(mcap), "IR_VIZ_MAP_PATH": map_path},
    )
    with cluster.bus() as bus:
        wait_until(lambda: bus.alive(keys.health("viz")), 60, "the viz liveliness token")
        stack = Stack(bus, map_path)
        try:
            result = asyncio.run(collect(f"ws://127.0.0.1:{port}", set(TOPICS), timeout=30))
        finally:
            stack.close()
    assert result["server"]["name"] == "intentreact"
    got = result["messages"]
    assert set(got) == set(TOPICS), sorted(set(TOPICS) - set(got))
    encodings = {ch["topic"]: ch["encoding"] for ch in result["channels"].values()}
    assert encodings[STATUS] == "json" and encodings[CAMERA] == "protobuf"
    assert got[CAMERA].format == "jpeg" and len(got[CAMERA].data) > 1000
    assert [t.child_frame_id for t in got[TF].transforms] == ["robot", "camera"]
    assert got[BEV_GRID].column_count == syn.BEV_SHAPE[0]
    assert len(got[PATH].entities[0].lines[0].points) == 3  # node 1 -> 2 -> 3 (the goal)
    assert got[STATUS]["v"] == 0.4
    assert math.isfinite(got[STATUS]["age_ms"])
    assert viz.stop(grace=10) == 0, viz.log()  # SIGINT: clean exit, MCAP finished
    assert "stopped received=" in viz.log()
    recorded = read_mcap(mcap)
    assert set(recorded) == set(TOPICS)
    assert recorded[CAMERA][0] == "protobuf" and recorded[CAMERA][1].format == "jpeg"
