"""The hop profiler runs end to end on a real router and echo service: every segment of a
round trip is measured, and the segments account for the round trip."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_hop_profile_prints_every_segment():
    out = subprocess.run(
        [sys.executable, str(REPO / "bench" / "hop_profile.py"), "--n", "20", "--sizes", "1KB"],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=REPO,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    rows = {}
    for line in out.stdout.splitlines():
        m = re.match(r"^(\S.*?)\s+(-?\d+\.\d+)$", line)
        if m:
            rows[m.group(1)] = float(m.group(2))
    segments = [k for k in rows if ":" in k]
    assert len(segments) == 15, rows
    assert all(v >= 0 for k, v in rows.items() if k in segments), rows
    total = rows["runtime round trip"]
    assert rows["raw zenoh round trip (interleaved)"] > 0 and total > 0
    # medians need not add up exactly; they must not exceed the whole by much
    assert 0.5 * total < sum(rows[k] for k in segments) < 1.5 * total
