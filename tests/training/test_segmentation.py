"""The segmenter's training side: labels from the simulator's instance image, the tiny config
end to end (loss drops), and the ONNX export reproducing torch through the torch-free path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from services.perception.estimated.segmentation import (
    INPUT_SHAPE,
    TRUNK_SHAPE,
    Segmenter,
    instances_from_maps,
    preprocess,
    subsample,
)
from training import segmentation as seg


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("seg")
    return out, seg.run(seg.get_config("tiny", out_dir=str(out)))


@pytest.fixture(scope="module")
def frame():
    """One robot-camera frame of version-2 training scene 0 (tiny config's first pose)."""
    obs, structure = seg.scene_observations(0, seg.get_config("tiny"))
    return obs[-1], structure


def test_tiny_config_trains_and_its_loss_drops(tiny_run):
    out, rec = tiny_run
    val = rec["loss"]["val"]
    assert val[-1] < 0.85 * val[0], val
    assert rec["loss"]["train"][-1] < rec["loss"]["train"][1], rec["loss"]["train"]
    assert rec["data"]["train_frames"] == 1 * 2 * 2  # scenes x heights x frames
    assert rec["loss"]["phase"] == ["start", "trunk", "trunk", "refine"]
    assert rec["model"]["output"] == [2, *INPUT_SHAPE]
    assert set(rec["val_metrics"]) == {"1.3m", "0.4m"}
    for name in (seg.ONNX_FILE, seg.CHECKPOINT_FILE, seg.RECORD_FILE):
        assert (out / name).is_file(), name


def test_onnx_runs_without_torch_and_matches_it(tiny_run, frame):
    out, _ = tiny_run
    o, _ = frame
    model = seg.load_checkpoint(out / seg.CHECKPOINT_FILE)
    segmenter = Segmenter(out / seg.ONNX_FILE)
    x = preprocess(o.rgb, o.depth, o.camera_height, o.intrinsics)
    with torch.no_grad():
        ref = model(torch.from_numpy(x)[None])[0].numpy()  # (2, h, w)
    got = segmenter.logits(x)
    assert got.shape == (2, *INPUT_SHAPE)
    np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-4)
    labels = segmenter(o.rgb, o.depth, o.camera_height, o.intrinsics)
    assert labels.shape == o.depth.shape and labels.dtype == np.int32
    # the whole pipeline agrees, not only the logits (a threshold flip would show here)
    expected = instances_from_maps(ref[0], ref[1], o.depth.shape)
    assert (labels != expected).mean() < 1e-3
    with pytest.raises(ValueError, match=r"float64 \(5, 240, 320\)"):
        segmenter.logits(x.astype(np.float64))


def test_labels_mark_structure_background_and_every_part_foreground(frame):
    o, structure = frame
    assert set(structure) == {0, 1, 3}  # version 2: only floor and ceiling are structure
    ids = subsample(o.instances, INPUT_SHAPE)
    y = seg.seg_labels(o.instances, structure)
    assert y.shape == (2, *INPUT_SHAPE) and y.dtype == np.uint8
    fg, bd = y[0].astype(bool), y[1].astype(bool)
    is_structure = np.isin(ids, structure)
    assert is_structure.any() and (~is_structure).any(), "the frame should see floor and walls"
    np.testing.assert_array_equal(fg, ~is_structure)  # every wall segment and object is fg
    assert not (bd & ~fg).any()
    assert bd.any()


def test_boundary_marks_one_side_of_each_id_change_and_mirrors_consistently():
    inst = np.full((240, 320), 1, np.int32)  # floor
    inst[:, 100:200] = 20  # a wall segment ...
    inst[:, 200:] = 21  # ... touching the next one
    y = seg.seg_labels(inst, (0, 1, 3), TRUNK_SHAPE)
    cols = np.nonzero(y[1].any(axis=0))[0]  # network columns 50..99 and 100..159
    np.testing.assert_array_equal(cols, [99])  # floor -> wall is no boundary: floor is not fg
    assert y[0][:, 50:].all() and not y[0][:, :50].any()
    ids = subsample(inst, TRUNK_SHAPE)
    mirrored = seg.labels_from_ids(ids[:, ::-1], (0, 1, 3))
    np.testing.assert_array_equal(mirrored[0], y[0][:, ::-1])
    np.testing.assert_array_equal(np.nonzero(mirrored[1].any(axis=0))[0], [59, 109])


def test_configs_refuse_bad_seeds_and_widths():
    with pytest.raises(ValueError, match="overlap"):
        seg.get_config("tiny", val_seeds="0-1")  # scene 0 is a training scene
    with pytest.raises(ValueError, match="evaluation-only"):
        seg.get_config("tiny", train_seeds="100000-100002")
    with pytest.raises(ValueError, match="divisible"):
        seg.get_config("tiny", widths=(4, 8, 16, 32, 64))
    with pytest.raises(ValueError, match="'no-such.pt': no such trunk checkpoint"):
        seg.run(seg.get_config("tiny", init_from="no-such.pt"))  # before any rendering
    with pytest.raises(ValueError, match="refine_steps=-1"):
        seg.get_config("tiny", refine_steps=-1)
    with pytest.raises(ValueError, match="unknown segmentation config"):
        seg.get_config("huge")


def test_cli_names_the_bad_config():
    from intentreact.cli import build_app

    result = CliRunner().invoke(build_app(), ["train", "seg", "--config", "huge"])
    assert result.exit_code != 0
    assert "huge" in result.output


def test_a_refined_net_starts_as_its_trunk_and_the_trunk_sees_the_frame_at_half_resolution(
    tmp_path, frame
):
    """The refinement's head starts at zero, so a fresh refined net on a trained trunk gives
    the trunk's maps, each pixel repeated 2x2; the trunk's fixed input resampling equals
    preprocess() at half resolution (RGB by area, depth and height nearest)."""
    o, _ = frame
    torch.manual_seed(0)
    trunk = seg.SegNet((4, 8, 16))
    for m in trunk.modules():  # non-trivial BatchNorm statistics
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.5, 0.5)
    path = tmp_path / seg.CHECKPOINT_FILE
    torch.save({"widths": [4, 8, 16], "state_dict": trunk.state_dict()}, path)
    refined = seg.SegNet((4, 8, 16), refine=4)
    seg._load_trunk(refined, path)
    x = torch.from_numpy(preprocess(o.rgb, o.depth, o.camera_height, o.intrinsics))[None]
    with torch.no_grad():
        coarse = trunk.eval()(x)[0].numpy()  # (2, 120, 160)
        full = refined.eval()(x)[0].numpy()  # (2, 240, 320)
        halved = torch.nn.functional.conv2d(x, trunk.halve, stride=2, groups=5)[0].numpy()
    assert coarse.shape == (2, *TRUNK_SHAPE) and full.shape == (2, *INPUT_SHAPE)
    np.testing.assert_allclose(full, np.repeat(np.repeat(coarse, 2, axis=1), 2, axis=2), atol=1e-5)
    np.testing.assert_allclose(halved[3:], x[0, 3:, ::2, ::2].numpy())  # depth, height: nearest
    rgb_half = x[0, :3].numpy().reshape(3, 120, 2, 160, 2).mean(axis=(2, 4))
    np.testing.assert_allclose(halved[:3], rgb_half, atol=1e-5)
    with pytest.raises(ValueError, match=r"widths \(4, 8, 16\), the config \(4, 8\)"):
        seg._load_trunk(seg.SegNet((4, 8), refine=4), path)


def test_cli_names_a_missing_trunk_before_rendering():
    from intentreact.cli import build_app

    result = CliRunner().invoke(
        build_app(), ["train", "seg", "--config", "tiny", "--init-from", "no-such-trunk.pt"]
    )
    assert result.exit_code == 2, result.output
    assert "no-such-trunk.pt" in result.output and "--init-from" in result.output
