"""The CI-sized training run learns, and writes checkpoints and loss curves."""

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
