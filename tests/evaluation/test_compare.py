"""`intentreact compare A B`: two result files paired over their common episodes."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from evaluation.compare import compare, read_rows, settings_differences, table
from evaluation.episode import EpisodeResult


def _row(seed: int, task: str, ok: bool, travelled: float = 10.0, method: str = "m") -> dict:
    return EpisodeResult(
        episode_id=f"{seed}-{task}-0",
        scene_seed=seed,
        task=task,
        index=0,
        method=method,
        experiment="main",
        success=ok,
        steps=50,
        shortest=10.0,
        travelled=travelled,
        initial_distance=10.0,
        final_distance=0.0 if ok else 5.0,
        collisions=0,
        heading_offset_deg=0.0,
    ).row()


def _write(path, rows) -> None:
    path.write_text("".join(json.dumps(r) + "\n" for r in rows) + '{"cut": ')


def test_paired_sr_spl_gains_and_losses_per_task():
    a = [_row(1, "imitate", True), _row(2, "imitate", True, 20.0), _row(3, "reverse", False)]
    a.append(_row(9, "reverse", True))  # only in A: left out and counted
    b = [_row(1, "imitate", False), _row(2, "imitate", True), _row(3, "reverse", True)]
    entries = {e["group"]: e for e in compare(a, b)}
    imitate, reverse, whole = entries["imitate"], entries["reverse"], entries["all"]
    assert imitate["n"] == 2 and imitate["sr_a"] == 1.0 and imitate["sr_b"] == 0.5
    assert imitate["spl_a"] == pytest.approx(0.75)  # (1 + 10/20) / 2
    assert imitate["d_sr"][0] == pytest.approx(0.5) and (imitate["gained"], imitate["lost"]) == (
        1,
        0,
    )
    assert reverse["d_sr"][0] == pytest.approx(-1.0) and (reverse["gained"], reverse["lost"]) == (
        0,
        1,
    )
    assert whole["n"] == 3 and (whole["gained"], whole["lost"]) == (1, 1)
    assert whole["d_spl"][0] == pytest.approx((1.0 + 0.5 - 0.0) / 3 - (0.0 + 1.0 + 1.0) / 3)
    assert whole["unpaired"] == 1
    text = table(list(entries.values()))
    assert "| imitate | 2 | 100.0 / 50.0 | +50.0 [" in text and "1 episodes ran in only one" in text


def test_files_and_errors(tmp_path):
    from intentreact.cli import build_app

    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    _write(a, [_row(1, "imitate", True), _row(2, "imitate", False)])
    _write(
        b,
        [
            _row(1, "imitate", False),
            _row(2, "imitate", False),
            _row(1, "imitate", True, method="x"),
        ],
    )
    assert len(read_rows(a)) == 2  # the cut last line is skipped
    with pytest.raises(ValueError, match="several methods"):
        read_rows(b)
    with pytest.raises(ValueError, match="no episode rows of method 'z'"):
        read_rows(a, "z")
    with pytest.raises(ValueError, match="no episode in common"):
        compare([_row(1, "imitate", True)], [_row(2, "imitate", True)])
    app = build_app()
    res = CliRunner().invoke(app, ["compare", str(a), str(b), "--method", "m"])
    assert res.exit_code == 0, res.output
    assert "| all | 2 | 50.0 / 0.0 | +50.0 [" in res.output
    res = CliRunner().invoke(app, ["compare", str(a), str(tmp_path / "none.jsonl")])
    assert res.exit_code == 2 and "no such file" in res.output


def test_settings_the_files_were_made_with_differently_are_named(tmp_path):
    from intentreact.cli import build_app

    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    base = [_row(1, "imitate", True), _row(2, "imitate", False)]
    screened = [r | {"env": {"IR_SAFETY_W_MAX": "1.5"}, "escape": True} for r in base]
    _write(a, screened)
    _write(b, [r | {"escape": True} for r in base])
    assert settings_differences(base, base) == []
    assert settings_differences(screened, base) == [
        "escape: A true; B (absent)",
        'env: A {"IR_SAFETY_W_MAX": "1.5"}; B (absent)',
    ]
    res = CliRunner().invoke(build_app(), ["compare", str(a), str(b)])
    assert res.exit_code == 0, res.output
    assert 'made differently: env: A {"IR_SAFETY_W_MAX": "1.5"}; B (absent)' in res.output
    assert "made differently: escape" not in res.output  # the same in both files
