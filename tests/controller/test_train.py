"""The CI-sized training run learns, and writes checkpoints and loss curves."""

import pytest

from services.controller.model import load_checkpoint
from training.train import get_config, run


def test_tiny_run_lowers_val_loss_by_30_percent(tmp_path):
    summary = run(get_config("tiny", out_dir=str(tmp_path)))
    res = summary["results"]
    assert res["none"]["val_final"] <= 0.7 * res["none"]["val_initial"], res["none"]
    # the intent-conditioned model must beat the base it started from by >= 30% too
    assert res["film"]["val_final"] <= 0.7 * res["film"]["val_initial"], res["film"]
    assert (tmp_path / "loss_curves.png").stat().st_size > 10_000
    ck = load_checkpoint(tmp_path / "intentreact.pt")
    assert ck.config.conditioning == "film" and ck.metrics["val_final"] == res["film"]["val_final"]
    assert (
        ck.data["val_scene_seeds"]
        and ck.data["train_samples"] + ck.data["val_samples"] == ck.data["samples"]
    )


def test_intent_noise_turns_a_share_of_the_intents_within_the_bound():
    import math

    import torch

    from training.train import turn_intent

    n = 4000
    angle = torch.rand(n) * 2 * math.pi
    intent = torch.stack([torch.cos(angle), torch.sin(angle)], dim=1)
    intent[:100] = 0.0  # no intent known
    out = turn_intent(intent, 30.0, 0.5, torch.Generator().manual_seed(0))
    assert torch.equal(out[:100], torch.zeros(100, 2))
    assert torch.allclose(out[100:].norm(dim=1), torch.ones(n - 100), atol=1e-5)
    turned = torch.atan2(
        intent[100:, 0] * out[100:, 1] - intent[100:, 1] * out[100:, 0],
        (intent[100:] * out[100:]).sum(dim=1),
    )
    moved = turned.abs() > 1e-4
    assert 0.45 < moved.float().mean() < 0.55  # the share
    assert turned.abs().max() <= math.radians(30.0) + 1e-5
    assert turned[moved].abs().max() > math.radians(25.0)  # and the whole range is used
    assert (turned[moved] > 0).float().mean().item() == pytest.approx(0.5, abs=0.06)
    same = turn_intent(intent, 30.0, 0.0, torch.Generator().manual_seed(0))
    assert torch.equal(same, intent)


def test_finetune_command_trains_a_copy_with_noisy_intents(tmp_path):
    import torch
    from typer.testing import CliRunner

    from intentreact.cli import build_app
    from training.dataset import save_shard
    from training.synthetic import make_synthetic

    run(get_config("tiny", out_dir=str(tmp_path / "w")))
    start = tmp_path / "w" / "intentreact.pt"
    data = tmp_path / "data"
    data.mkdir()
    save_shard(data / "scene00000.npz", make_synthetic(256, seed=1))
    out = tmp_path / "ft" / "intentreact.pt"
    args = ["train", "finetune", "--from", str(start), "--data-dir", str(data), "--steps", "5"]
    res = CliRunner().invoke(build_app(), [*args, "-o", str(out)])
    assert res.exit_code == 0, res.output
    ck, before = load_checkpoint(out), load_checkpoint(start)
    assert ck.data["finetune"]["intent_noise_deg"] == 30.0 and ck.data["finetune"]["steps"] == 5
    assert ck.data["finetune"]["samples"] == 256 and ck.metrics["finetune"]["val_final"] > 0
    assert ck.config == before.config
    moved = [
        not torch.equal(a, b)
        for a, b in zip(ck.state_dict.values(), before.state_dict.values(), strict=True)
    ]
    assert any(moved)
    res = CliRunner().invoke(build_app(), [*args, "-o", str(start)])
    assert res.exit_code != 0 and "another file" in res.output
    res = CliRunner().invoke(
        build_app(),
        ["train", "finetune", "--from", str(start), "--data-dir", str(tmp_path)] + ["-o", str(out)],
    )
    assert res.exit_code != 0 and "scene*.npz" in res.output
