"""Offline CLI commands: map show, intent say --dry-run, clear errors."""

from __future__ import annotations

from typer.testing import CliRunner

from intentreact.cli import build_app as cli_app
from services.planner.builder import build_map
from services.planner.cli import intent_app
from services.planner.synthetic import corridor_traversal
from shared.mapfile import save_map


def test_map_show_writes_a_png(tmp_path):
    path = save_map(build_map(corridor_traversal(steps=5, objects_per_side=4)), tmp_path / "m.map")
    out = tmp_path / "m.png"
    r = CliRunner().invoke(cli_app(), ["map", "show", str(path), "-o", str(out), "--no-scene"])
    assert r.exit_code == 0, r.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_map_show_bad_file_names_it(tmp_path):
    bad = tmp_path / "nope.map"
    bad.write_bytes(b"\x00")
    r = CliRunner().invoke(cli_app(), ["map", "show", str(bad)])
    assert r.exit_code != 0 and "nope.map" in str(r.exception)


def test_say_dry_run_and_bad_grammar():
    r = CliRunner().invoke(
        intent_app, ["say", "go straight, then turn right at the end", "--dry-run"]
    )
    assert r.exit_code == 0
    assert r.output.splitlines() == [
        "step 1: heading +0 deg default time",
        "step 2: heading -90 deg until turned",
    ]
    r = CliRunner().invoke(intent_app, ["say", "jump left", "--dry-run"])
    assert r.exit_code != 0 and "jump left" in str(r.exception)
