"""Run several services' logic in one process, wired by their `inputs` exactly as the bus
would wire them, through the same `ServiceCore` checks the real services apply. The
benchmark and tests use it to step the very same logic modules in lock-step."""

from __future__ import annotations

from collections import deque

from shared import clock, codec
from shared.messages import Message
from shared.service import Logic, ServiceConfig, ServiceCore


class InProcess:
    """`publish(key, msg)` delivers to every logic subscribed to `key`, then everything they
    publish, breadth first (the order messages would arrive over one router). With
    `wire=True` each delivery goes through the codec as it would on the bus. `log` keeps the
    last `log_size` messages published, in order (None: every one; a benchmark episode's
    frames alone are about 0.6 MB a step)."""

    def __init__(
        self,
        logics: dict[str, Logic],
        cfg: ServiceConfig | None = None,
        wire: bool = False,
        log_size: int | None = 256,
    ) -> None:
        if log_size is not None and log_size < 0:
            raise ValueError(f"log_size={log_size}: must be >= 0 messages, or None for all")
        cfg = cfg or ServiceConfig(max_age_s=0)
        self.robot_id = cfg.bus.robot_id
        self.cores = {name: ServiceCore(name, cfg, logic) for name, logic in logics.items()}
        self.wire = wire
        self.log: deque[tuple[str, Message]] = deque(maxlen=log_size)

    def publish(
        self, key: str, msg: Message, now: float | None = None
    ) -> list[tuple[str, Message]]:
        now = clock.now() if now is None else now
        queue: deque[tuple[str, Message]] = deque([(key, msg)])
        out: list[tuple[str, Message]] = []
        while queue:
            k, m = queue.popleft()
            m.robot_id = self.robot_id  # as Bus.publish does
            m.sent = now
            if self.wire:
                m = codec.decode(codec.encode(m))
            out.append((k, m))
            for core in self.cores.values():
                spec = core.logic.inputs.get(k)
                if spec is not None:
                    core.counters.received += 1
                    produced = core.on_message(k, m, now, spec[1])
                    core.counters.published += len(produced)
                    queue.extend(produced)
        self.log.extend(out)
        return out

    def tick(self, now: float | None = None) -> list[tuple[str, Message]]:
        now = clock.now() if now is None else now
        out = []
        for core in self.cores.values():
            if core.logic.tick_hz:
                for k, m in core.on_tick(now):
                    out += self.publish(k, m, now)
        return out
