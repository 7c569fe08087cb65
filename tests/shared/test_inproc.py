"""InProcess wires logics by their inputs, breadth first, through the same checks."""

from __future__ import annotations

import pytest

from shared.inproc import InProcess
from shared.messages import IntentSelect
from tests.shared.echo_service import EchoConfig, EchoLogic


def test_chain_delivers_breadth_first_and_rejects_like_the_service():
    a = EchoLogic(EchoConfig(in_key="k/a", out_key="k/b"))
    b = EchoLogic(EchoConfig(in_key="k/b", out_key="k/c"))
    for wire in (False, True):
        ip = InProcess({"a": a, "b": b}, wire=wire)
        out = ip.publish("k/a", IntentSelect(source="x", seq=5))
        assert [k for k, _ in out] == ["k/a", "k/b", "k/c"]
        assert out[-1][1].seq == 5 and out[-1][1].source == "x"
        assert ip.publish("k/a", IntentSelect(source="reject-me"))[-1][0] == "k/a"
        assert ip.cores["a"].counters.rejected == {"bad_source": 1}


def test_the_log_keeps_the_last_messages_only_unless_told_to_keep_all():
    # a benchmark episode publishes a camera frame (~0.6 MB) every step: a log of everything
    # held about 250 MB per 300-step episode in each worker
    a = EchoLogic(EchoConfig(in_key="k/a", out_key="k/b"))
    bounded, everything = InProcess({"a": a}, log_size=4), InProcess({"a": a}, log_size=None)
    for seq in range(10):
        for ip in (bounded, everything):
            ip.publish("k/a", IntentSelect(source="x", seq=seq))
    assert [(k, m.seq) for k, m in bounded.log] == [("k/a", 8), ("k/b", 8), ("k/a", 9), ("k/b", 9)]
    assert len(everything.log) == 20
    assert InProcess({"a": a}).log.maxlen == 256  # the default: a few steps' worth
    with pytest.raises(ValueError, match="log_size=-1"):
        InProcess({"a": a}, log_size=-1)
