"""The declared dataflow: every service logic names its `inputs` and `outputs`; together with
what operators and tools publish they must form a closed graph. `check` lists what is wrong
(an input nobody produces, one key carrying two message types); `render` draws it as text."""

from __future__ import annotations

from dataclasses import dataclass

from shared import keys
from shared.messages import Goal, Intent, IntentSelect, SimReset, VelocityCommand
from shared.service import Logic


@dataclass(frozen=True)
class Node:
    name: str
    inputs: dict[str, str]  # key suffix -> message class name
    outputs: dict[str, str]

    @staticmethod
    def of(name: str, logic: Logic) -> Node:
        return Node(
            name,
            {k: cls.__name__ for k, (cls, _policy) in logic.inputs.items()},
            {k: cls.__name__ for k, cls in logic.outputs.items()},
        )


# What people and tools publish (the `intentreact` CLI, the benchmark): the graph's sources.
OPERATOR = Node(
    "operator",
    {},
    {
        keys.GOAL: Goal.__name__,
        keys.INTENT_SELECT: IntentSelect.__name__,
        keys.intent("operator"): Intent.__name__,
        keys.SIM_RESET: SimReset.__name__,
        keys.TELEOP: VelocityCommand.__name__,
    },
)


def check(nodes: list[Node]) -> list[str]:
    """Problems of the graph, one sentence each; empty when every input has a producer."""
    problems = []
    produced: dict[str, dict[str, str]] = {}  # key -> producer -> message class
    for n in nodes:
        for k, cls in n.outputs.items():
            produced.setdefault(k, {})[n.name] = cls
    for n in nodes:
        for k, cls in sorted(n.inputs.items()):
            makers = produced.get(k)
            if not makers:
                problems.append(f"{n.name} reads {k!r} ({cls}) but nothing produces it")
                continue
            wrong = {p: c for p, c in makers.items() if c != cls}
            if wrong:
                problems.append(f"{n.name} reads {k!r} as {cls} but {wrong} publish other types")
    return problems


def edges(nodes: list[Node]) -> list[tuple[str, str, str, str]]:
    """(producer, key, message class, consumer), sorted; consumer '(tools)' when no service
    reads it (tools do: e.g. the benchmark reads the simulator's truth)."""
    out = []
    for p in nodes:
        for k, cls in p.outputs.items():
            readers = [c.name for c in nodes if k in c.inputs] or ["(tools)"]
            out += [(p.name, k, cls, r) for r in readers]
    return sorted(out)


def render(nodes: list[Node]) -> str:
    rows = edges(nodes)
    w1 = max(len(r[0]) for r in rows)
    w2 = max(len(r[1]) + len(r[2]) + 3 for r in rows)
    return "\n".join(f"{p:<{w1}} --{f'{k} [{c}]':<{w2}} --> {r}" for p, k, c, r in rows)
