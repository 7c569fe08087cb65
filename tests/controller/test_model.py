"""Waypoint network: identity at initialisation, stage freezing, output invariants, checkpoints."""

import numpy as np
import pytest
import torch

from services.controller.model import (
    ModelConfig,
    WaypointNet,
    frozen,
    load_base_into,
    load_checkpoint,
    save_checkpoint,
)
from training.dataset import TensorData
from training.synthetic import make_synthetic
from training.train import get_config, train_stage

SMALL = dict(width=8, blocks_per_stage=1, head_dim=64)


def trained_base() -> WaypointNet:
    torch.manual_seed(0)
    base = WaypointNet(ModelConfig(conditioning="none", **SMALL))
    with torch.no_grad():  # perturb away from init so the check is not trivially about zeros
        for p in base.parameters():
            p.add_(0.05 * torch.randn_like(p))
    return base.eval()


@pytest.mark.parametrize("cond", ["film", "concat", "sign", "film+dist"])
def test_conditioned_model_at_init_reproduces_base_for_any_intent(cond):
    base = trained_base()
    model = WaypointNet(ModelConfig(conditioning=cond, **SMALL))
    load_base_into(model, base.state_dict())
    model.eval()
    gen = torch.Generator().manual_seed(1)
    costmap = torch.randn(16, 8, 60, 80, generator=gen)
    angles = torch.linspace(-np.pi, np.pi, 16)
    intent = (
        torch.stack([torch.cos(angles), torch.sin(angles)], 1)
        * torch.rand(16, 1, generator=gen)
        * 3
    )
    remaining = torch.rand(16, generator=gen) * 30
    with torch.no_grad():
        ref = base(costmap)
        out = model(costmap, intent, remaining)
    assert torch.max(torch.abs(out - ref)) <= 1e-6


def test_film_only_stage_changes_only_film_params():
    base = trained_base()
    model = WaypointNet(ModelConfig(conditioning="film", **SMALL))
    load_base_into(model, base.state_dict())
    before = {k: v.clone() for k, v in model.state_dict().items()}
    data = TensorData(make_synthetic(64, seed=2))
    cfg = get_config("tiny", eval_every=1000)
    train_stage(
        model,
        model.conditioning_parameters(),
        data,
        data,
        5,
        1e-2,
        cfg,
        torch.Generator().manual_seed(0),
        "film-only",
    )
    after = model.state_dict()
    changed = {k for k in before if not torch.equal(before[k], after[k])}
    assert changed, "the FiLM-only stage must change FiLM parameters"
    assert all(k.startswith("film.") for k in changed), sorted(changed)
    assert {k for k in before if k.startswith("film.mlp.2")} <= changed
    assert all(p.requires_grad for p in model.parameters()), "stage must unfreeze on exit"


def test_output_shape_cumsum_and_unit_headings():
    model = WaypointNet(ModelConfig(conditioning="film", **SMALL)).eval()
    with torch.no_grad():
        out = model(torch.randn(3, 8, 60, 80), torch.randn(3, 2))
    assert out.shape == (3, 10, 4)
    torch.testing.assert_close(torch.linalg.norm(out[..., 2:], dim=-1), torch.ones(3, 10))


def test_variant_without_intent_is_refused():
    model = WaypointNet(ModelConfig(conditioning="film", **SMALL))
    with pytest.raises(AssertionError, match="needs intent"):
        model(torch.randn(1, 8, 60, 80))


def test_bad_config_names_the_value():
    with pytest.raises(ValueError, match="conditioning='films'"):
        ModelConfig(conditioning="films")


def test_checkpoint_roundtrip_carries_config_data_metrics(tmp_path):
    model = WaypointNet(ModelConfig(conditioning="film+dist", **SMALL)).eval()
    path = tmp_path / "m.pt"
    save_checkpoint(path, model, {"source": "synthetic", "scene_seeds": [1, 2]}, {"val_final": 0.1})
    ck = load_checkpoint(path)
    assert (
        ck.config == model.cfg
        and ck.data["scene_seeds"] == [1, 2]
        and ck.metrics["val_final"] == 0.1
    )
    x, z, r = torch.randn(2, 8, 60, 80), torch.randn(2, 2), torch.rand(2)
    with torch.no_grad():
        torch.testing.assert_close(ck.build()(x, z, r), model(x, z, r), rtol=0, atol=0)


def test_missing_or_corrupt_checkpoint_names_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.pt"):
        load_checkpoint(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="bad.pt"):
        load_checkpoint(bad)


@pytest.mark.parametrize("cond", ["none", "film", "concat", "sign", "film+dist"])
def test_frozen_network_gives_the_same_waypoints_bit_for_bit(cond):
    """Inference runs the traced, frozen network: its waypoints must equal the module's
    exactly (benchmark rows reproduce bit for bit), and a weight changed in place after
    freezing must never be served stale."""
    torch.manual_seed(2)
    model = WaypointNet(ModelConfig(conditioning=cond, **SMALL))
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))
    model.eval()
    net = frozen(model)
    assert frozen(model) is net  # made once per model
    gen = torch.Generator().manual_seed(3)
    for _ in range(8):
        costmap = torch.rand(1, 8, 60, 80, generator=gen) * 20
        a = torch.rand(1, generator=gen) * 6.28
        intent = torch.stack([torch.cos(a), torch.sin(a)], 1)
        remaining = torch.rand(1, generator=gen) * 30
        with torch.inference_mode():
            assert torch.equal(net(costmap, intent, remaining), model(costmap, intent, remaining))
    with torch.no_grad():
        model.proj.bias.add_(1.0)
    again = frozen(model)
    assert again is not net
    with torch.inference_mode():
        assert torch.equal(again(costmap, intent, remaining), model(costmap, intent, remaining))
