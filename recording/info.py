"""`intentreact record info`: channels, message counts, rates and duration of a recording,
plus what the recorder counted (dropped, unknown) from the file's metadata."""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader

from recording.record import METADATA_NAME


class RecordingError(RuntimeError):
    """A file that is not a readable (finished) MCAP recording; the message names it."""


@dataclass(frozen=True)
class ChannelInfo:
    topic: str
    schema: str
    schema_version: str
    count: int
    rate_hz: float  # count / the file's duration


@dataclass(frozen=True)
class Info:
    path: Path
    duration_s: float
    messages: int
    channels: list[ChannelInfo]
    recorder: dict[str, str]  # the recorder's own counters (empty for foreign files)


def info(path: str | Path) -> Info:
    path = Path(path)
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            meta = {}
            for m in reader.iter_metadata():
                if m.name == METADATA_NAME:
                    meta = dict(m.metadata)
    except (OSError, McapError, ValueError, struct.error) as e:  # the reader's errors vary
        raise RecordingError(f"cannot read recording {path}: {e}") from e
    if summary is None or summary.statistics is None:
        raise RecordingError(f"recording {path} has no summary (not finished?)")
    st = summary.statistics
    duration = max(0.0, (st.message_end_time - st.message_start_time) * 1e-9)
    rows = []
    for cid, ch in sorted(summary.channels.items()):
        n = st.channel_message_counts.get(cid, 0)
        schema = summary.schemas.get(ch.schema_id)
        rows.append(
            ChannelInfo(
                topic=ch.topic,
                schema=ch.metadata.get("schema", schema.name if schema else ""),
                schema_version=ch.metadata.get("schema_version", ""),
                count=n,
                rate_hz=n / duration if duration > 0 else 0.0,
            )
        )
    return Info(path, duration, st.message_count, rows, meta)


def render(i: Info) -> str:
    w = max([len(c.topic) for c in i.channels] + [5])
    lines = [
        f"{i.path}: {i.messages} messages, {len(i.channels)} channels, {i.duration_s:.2f} s",
        f"{'topic':<{w}}  {'schema':<18} {'ver':>3} {'count':>8} {'rate Hz':>8}",
    ]
    for c in i.channels:
        lines.append(
            f"{c.topic:<{w}}  {c.schema:<18} {c.schema_version:>3} {c.count:>8} {c.rate_hz:8.2f}"
        )
    if i.recorder:
        r = i.recorder
        lines.append(
            f"recorder: received={r.get('received', '?')} written={r.get('written', '?')} "
            f"dropped={r.get('dropped', '?')} unknown={r.get('unknown', '?')}"
            + (f" ({r['dropped_by_key']})" if r.get("dropped_by_key") else "")
        )
    return "\n".join(lines)
