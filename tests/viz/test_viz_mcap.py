"""The SDK sink writes every channel to MCAP (no server, no Zenoh): each topic is in the
file with its schema and decodes back."""

from __future__ import annotations

import pytest

from services.viz import synthetic as syn
from services.viz.config import VizConfig
from services.viz.logic import CAMERA, STATUS, TOPICS, VizLogic
from services.viz.sink import FoxgloveSink, mcap_file
from shared import keys
from tests.viz.mcap_read import read_mcap


def test_mcap_recording_holds_every_channel(tmp_path):
    path = tmp_path / "run.mcap"
    cfg = VizConfig(
        serve=False, mcap_path=str(path), map_path=str(syn.write_map(tmp_path / "m.irmap"))
    )
    sink = FoxgloveSink(cfg, TOPICS)
    try:
        assert all(sink.wants(t) for t in TOPICS)  # the file takes every topic
        logic = VizLogic(cfg, sink)
        t0 = 1_700_000_000.0
        logic.tick(t0)
        for i in range(5):
            t = t0 + 0.1 * i
            logic.handle(keys.FRAME, syn.frame(i, t, (0.1 * i, 0.0, 0.0)), t)
            logic.handle(keys.GUIDANCE, syn.guidance(i, t, subgoal=1), t)
            logic.handle(keys.WAYPOINTS, syn.waypoints(i, t), t)
            logic.handle(keys.CMD, syn.command(i, t), t)
    finally:
        sink.close()
    got = read_mcap(path)
    assert set(got) == set(TOPICS)
    assert got[CAMERA][0] == "protobuf" and got[CAMERA][2] == 5
    assert got[CAMERA][1].format == "jpeg"
    assert got[STATUS][0] == "json" and got[STATUS][1]["reason"] == "clear"


def test_mcap_path_template_and_no_silent_overwrite(tmp_path):
    assert "{time}" not in mcap_file(str(tmp_path / "viz-{time}.mcap"))
    path = tmp_path / "taken.mcap"
    path.write_bytes(b"keep me")
    with pytest.raises(Exception):  # noqa: B017 - the SDK raises its own error type
        FoxgloveSink(VizConfig(serve=False, mcap_path=str(path)), TOPICS)
    assert path.read_bytes() == b"keep me"
