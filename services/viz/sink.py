"""Where the records go: one Foxglove channel per topic in a context of its own, served by
the SDK's WebSocket server and/or written by its MCAP writer (same channels, same bytes)."""

from __future__ import annotations

import json
import logging
import threading
import time
from typing import Any

import foxglove
from foxglove import channels as fc

from services.viz.config import VizConfig
from services.viz.logic import Record

log = logging.getLogger("intentreact.viz")


def _channel(topic: str, kind: Any, context: foxglove.Context) -> Any:
    if isinstance(kind, dict):  # a JSON channel with a named JSON schema
        schema = foxglove.Schema(
            name=kind["title"], encoding="jsonschema", data=json.dumps(kind).encode()
        )
        return foxglove.Channel(topic, schema=schema, message_encoding="json", context=context)
    return getattr(fc, f"{kind.__name__}Channel")(topic, context=context)


def mcap_file(template: str) -> str:
    return template.replace("{time}", time.strftime("%Y%m%d-%H%M%S"))


class _Subscriptions:
    """Server listener (SDK threads): which topics were subscribed to since last asked, and
    how many subscriptions are open."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._fresh: set[str] = set()
        self.open = 0

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._fresh.add(channel.topic)
            self.open += 1

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self.open = max(0, self.open - 1)

    def take(self) -> set[str]:
        with self._lock:
            fresh, self._fresh = self._fresh, set()
            return fresh


class FoxgloveSink:
    """Channels for `topics`, the server (cfg.serve) and the MCAP writer (cfg.mcap_path).
    `wants` asks the SDK whether any sink (a subscribed viewer, the file) takes a topic."""

    def __init__(self, cfg: VizConfig, topics: dict[str, Any], name: str = "intentreact") -> None:
        self.context = foxglove.Context()
        self.channels = {t: _channel(t, kind, self.context) for t, kind in topics.items()}
        self.server: foxglove.WebSocketServer | None = None
        self.mcap: foxglove.MCAPWriter | None = None
        self.mcap_path = ""
        self.subscriptions = _Subscriptions()
        try:
            if cfg.mcap_path:
                self.mcap_path = mcap_file(cfg.mcap_path)
                self.mcap = foxglove.open_mcap(
                    self.mcap_path, allow_overwrite=cfg.mcap_overwrite, context=self.context
                )
                log.info("service=viz mcap=%s recording", self.mcap_path)
            if cfg.serve:
                self.server = foxglove.start_server(
                    name=name,
                    host=cfg.host,
                    port=cfg.port,
                    context=self.context,
                    server_listener=self.subscriptions,
                )
                log.info("service=viz foxglove=ws://%s:%d", cfg.host, self.server.port)
        except Exception:
            self.close()
            raise

    @property
    def port(self) -> int | None:
        return self.server.port if self.server is not None else None

    def wants(self, topic: str) -> bool:
        return self.channels[topic].has_sinks()

    def log(self, records: list[Record]) -> None:
        for r in records:
            self.channels[r.topic].log(r.message, log_time=r.log_time_ns)

    def fresh(self) -> set[str]:
        return self.subscriptions.take()

    def stats(self) -> dict:
        return {"subscriptions": self.subscriptions.open, "mcap": self.mcap_path}

    def close(self) -> None:
        """Finish the MCAP file (its index and summary are written on close), stop serving."""
        if self.mcap is not None:
            self.mcap.close()
            self.mcap = None
            log.info("service=viz mcap=%s closed", self.mcap_path)
        if self.server is not None:
            self.server.stop()
            self.server = None
