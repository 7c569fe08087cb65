"""The one wall clock the runtime reads: `time.time()` plus this process's offset.

Message stamps, `sent` and the `now` a service's logic sees all come from `now()`. The offset
is zero unless a service is configured with `clock_offset_s` (ServiceConfig), which lets a test
run a service as if its host's clock were off, the way an offboard computer's clock can be.
Nothing compares this clock with another host's stamps for freshness: see shared.freshness."""

from __future__ import annotations

import math
import time

_offset_s = 0.0


def now() -> float:
    return time.time() + _offset_s


def set_offset(seconds: float) -> None:
    """Make `now()` read `seconds` ahead of (negative: behind) the host clock."""
    global _offset_s
    if not math.isfinite(seconds):
        raise ValueError(f"clock offset {seconds!r}: must be a finite number of seconds")
    _offset_s = float(seconds)


def offset() -> float:
    return _offset_s
