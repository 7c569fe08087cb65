"""`intentreact train vlad` on one training scene: a loadable vocabulary of k words with its
record, never from evaluation scenes; its VLAD vectors put a teach image closest to itself."""

from __future__ import annotations

import json

import pytest

from services.perception.estimated.features import extract_rootsift
from services.perception.estimated.vlad import PlaceIndex, load_vocabulary, vlad_encode
from training.vlad import RECORD_FILE, VOCABULARY_FILE, run, teach_images


def test_vocabulary_from_one_training_scene(tmp_path):
    meta = run("3", k=8, out_dir=str(tmp_path))
    vocab = load_vocabulary(tmp_path / VOCABULARY_FILE)
    assert vocab.k == 8 and vocab.centers.shape == (8, 128)
    assert json.loads((tmp_path / RECORD_FILE).read_text())["images"] == meta["images"] > 0
    images = teach_images(3, heights=(None,))
    index = PlaceIndex(vocab, (160.0, 160.0, 160.0, 120.0), rerank=0)
    feats = [extract_rootsift(im) for im in images[:6]]
    for f in feats:
        index.add(f)
    found = [int(index.search(vlad_encode(vocab, f.descriptors), 1)[0][0]) for f in feats]
    assert found == list(range(len(feats)))


def test_evaluation_scenes_are_refused(tmp_path):
    with pytest.raises(ValueError, match="evaluation"):
        run("99999-100001", k=8, out_dir=str(tmp_path))
    assert not any(tmp_path.iterdir())


def test_the_shipped_vocabulary_loads_with_its_record():
    from shared.launcher import REPO

    vocab = load_vocabulary(REPO / "weights" / "vlad" / VOCABULARY_FILE)
    record = json.loads((REPO / "weights" / "vlad" / RECORD_FILE).read_text())
    assert vocab.k == record["k"] == 64 and record["seeds"] == "0-39"
