"""Map files written by several benchmark workers at once: each writes a temporary file of its
own and renames it, so none trips over another's."""

from __future__ import annotations

import multiprocessing as mp
from pathlib import Path

import numpy as np
import pytest

from services.perception.estimated.features import DESCRIPTOR_DIM, Features
from services.perception.estimated.mapfeatures import load_map_features, save_map_features
from shared.mapfile import private_tmp, replacing

IMAGES = 3


def features() -> list[Features]:
    rng = np.random.default_rng(0)
    return [
        Features(
            rng.random((40, 2), dtype=np.float32),
            rng.random((40, DESCRIPTOR_DIM), dtype=np.float32) / 8,
        )
        for _ in range(IMAGES)
    ]


def write_many(map_path: str) -> None:
    feats = features()
    for _ in range(200):
        save_map_features(feats, map_path)


def test_temporary_names_are_private_to_the_process(tmp_path: Path) -> None:
    a = private_tmp(tmp_path / "m.irmap")
    assert a.parent == tmp_path and a != tmp_path / "m.irmap" and a.name.endswith(".tmp")
    assert private_tmp(tmp_path / "m.irmap", ".tmp.npz").name.endswith(".tmp.npz")


def test_replacing_renames_a_whole_file_and_leaves_nothing_on_error(tmp_path: Path) -> None:
    target = tmp_path / "m.irmap.goal"
    target.write_text("old\n")
    with pytest.raises(RuntimeError, match="half written"):
        with replacing(target) as tmp:
            tmp.write_text("ne")
            raise RuntimeError("half written")
    assert target.read_text() == "old\n"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["m.irmap.goal"]
    with replacing(target) as tmp:
        tmp.write_text("new\n")
        assert target.read_text() == "old\n"  # untouched until the block ends
    assert target.read_text() == "new\n"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["m.irmap.goal"]


def test_two_processes_writing_the_same_features_file(tmp_path: Path) -> None:
    map_path = str(tmp_path / "m.irmap")
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=write_many, args=(map_path,)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0, 0]
    back = load_map_features(map_path, IMAGES)
    assert [len(f) for f in back] == [40] * IMAGES
    assert sorted(x.name for x in tmp_path.iterdir()) == ["m.irmap.features.npz"]
