"""Read an MCAP file back: {topic: (channel encoding, first decoded message, count)}."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from tests.viz.foxglove_client import decode_payload


def read_mcap(path: str | Path) -> dict[str, tuple[str, Any, int]]:
    out: dict[str, tuple[str, Any, int]] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.topic in out:
                enc, first, n = out[channel.topic]
                out[channel.topic] = (enc, first, n + 1)
                continue
            decoded = decode_payload(
                channel.message_encoding, schema.name, schema.data, message.data
            )
            out[channel.topic] = (channel.message_encoding, decoded, 1)
    return out
