"""InProcess wires logics by their inputs, breadth first, through the same checks."""

from __future__ import annotations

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
