"""The stack's declared dataflow is closed, the README shows it, and the check catches an
input with no producer or a key carrying two message types."""

from __future__ import annotations

import pytest

from intentreact.graph import README, readme_block, stack_nodes
from shared import keys
from shared.dataflow import Node, check, edges, render


@pytest.fixture(scope="module")
def nodes():
    return stack_nodes()


def test_stack_graph_is_closed_and_in_the_readme(nodes):
    assert check(nodes) == []
    names = {n.name for n in nodes}
    assert {"perception", "planner", "controller", "safety", "sim", "operator"} <= names
    assert ("safety", keys.CMD, "VelocityCommand", "sim") in edges(nodes)
    assert readme_block(README.read_text()) == render(nodes), (
        "README diagram is stale: run `intentreact graph --readme`"
    )


def test_input_without_producer_is_reported(nodes):
    typo = Node("viewer", {"planner/guidnce": "Guidance"}, {})
    problems = check([*nodes, typo])
    assert len(problems) == 1
    assert "viewer reads 'planner/guidnce' (Guidance) but nothing produces it" in problems[0]


def test_one_key_with_two_message_types_is_reported(nodes):
    liar = Node("liar", {}, {keys.WAYPOINTS: "Guidance"})
    problems = check([*nodes, liar])
    assert any("safety reads 'controller/waypoints' as Waypoints" in p for p in problems)
