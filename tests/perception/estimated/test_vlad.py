"""VLAD vocabulary, encoding, place search with re-ranking, and the vocabulary file."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from services.perception.estimated.features import Features, extract_rootsift
from services.perception.estimated.synthetic import default_intrinsics, make_texture
from services.perception.estimated.vlad import (
    PlaceIndex,
    Vocabulary,
    VocabularyError,
    load_vocabulary,
    recall_at_1,
    save_vocabulary,
    train_vocabulary,
    vlad_encode,
)

K = default_intrinsics()
# 12 map images: 320x240 crops of an 800x480 texture on a 4 x 3 grid, half-overlapping.
ORIGINS = [(c * 160, r * 120) for r in range(3) for c in range(4)]


@pytest.fixture(scope="module")
def place_data():
    rng = np.random.default_rng(3)
    big = make_texture((480, 800), rng)
    maps = [extract_rootsift(big[y : y + 240, x : x + 320]) for x, y in ORIGINS]
    queries = []
    for x, y in ORIGINS:
        # Revisit: up to 40 px off, brighter, more contrast, sensor noise.
        dx, dy = rng.integers(-40, 41, size=2)
        x2, y2 = np.clip(x + dx, 0, 480), np.clip(y + dy, 0, 240)
        q = cv2.convertScaleAbs(big[y2 : y2 + 240, x2 : x2 + 320], alpha=1.15, beta=-10)
        q = np.clip(q + rng.normal(0, 4, q.shape), 0, 255).astype(np.uint8)
        queries.append(extract_rootsift(q))
    # The vocabulary is learnt elsewhere (another texture), as NetVLAD is trained off-map.
    train = extract_rootsift(make_texture((480, 640), np.random.default_rng(99))).descriptors
    return maps, queries, train


def _localise(vocab, maps, queries, rerank=5, top_k=5):
    index = PlaceIndex(vocab, K, rerank=rerank)
    for f in maps:
        index.add(f)
    best = [index.query(q, top_k).best for q in queries]
    first = [index.search(vlad_encode(vocab, q.descriptors), 1)[0][0] for q in queries]
    return np.array(best), np.array(first)


def test_recall_at_1_on_revisits(place_data):
    maps, queries, train = place_data
    vocab = train_vocabulary(train, k=32, seed=0)
    best, first = _localise(vocab, maps, queries)
    truth = np.arange(len(ORIGINS))
    # Measured 12/12 for both; one miss is tolerated.
    assert recall_at_1(best, truth) >= 11 / 12
    assert recall_at_1(first, truth) >= 11 / 12


def test_reranking_repairs_a_weak_vocabulary(place_data):
    # One word: VLAD is little more than a mean descriptor (measured 5/12 right);
    # re-ranking all 12 by verified inliers must find every place.
    maps, queries, train = place_data
    vocab = train_vocabulary(train, k=1, seed=0)
    best, first = _localise(vocab, maps, queries, rerank=12, top_k=12)
    truth = np.arange(len(ORIGINS))
    assert recall_at_1(first, truth) <= 8 / 12
    assert recall_at_1(best, truth) == 1.0


def test_query_reports_reranked_candidates(place_data):
    maps, queries, train = place_data
    vocab = train_vocabulary(train, k=16, seed=0)
    index = PlaceIndex(vocab, K, rerank=3)
    for f in maps:
        index.add(f)
    m = index.query(queries[5], top_k=6)
    assert m.best == 5 == m.candidates[0] and len(set(m.candidates.tolist())) == 6
    assert np.all(np.diff(m.inliers[:3]) <= 0) and np.all(m.inliers[3:] == 0)
    assert m.inliers[0] >= 15
    assert PlaceIndex(vocab, K).query(queries[0]).best == -1


def test_encoding_is_normalised_and_burst_invariant(place_data):
    _maps, queries, train = place_data
    vocab = train_vocabulary(train, k=16, seed=0)
    d = queries[0].descriptors
    v = vlad_encode(vocab, d)
    assert v.shape == (16 * 128,) and np.linalg.norm(v) == pytest.approx(1.0, abs=1e-5)
    assert not np.any(vlad_encode(vocab, d[:0]))
    # Intra-normalisation: repeating every descriptor of one word (a burst, e.g. a repeated
    # pattern) leaves the vector unchanged.
    word = np.linalg.norm(d[:, None, :] - vocab.centers[None], axis=2).argmin(1)
    burst = np.vstack([d] + [d[word == word[0]]] * 9)
    assert vlad_encode(vocab, burst) == pytest.approx(v, abs=1e-5)


def test_training_is_deterministic_for_a_seed(place_data):
    train = place_data[2]
    a = train_vocabulary(train, k=8, seed=1)
    assert np.array_equal(a.centers, train_vocabulary(train, k=8, seed=1).centers)
    assert not np.array_equal(a.centers, train_vocabulary(train, k=8, seed=2).centers)
    assert a.k == 8 and a.metadata["seed"] == 1
    with pytest.raises(ValueError):
        train_vocabulary(train[:5], k=8)
    with pytest.raises(ValueError):
        train_vocabulary(train[:, :64], k=8)


def test_vocabulary_file_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    vocab = Vocabulary(rng.random((4, 128), dtype=np.float32), {"source": "test", "k": 4})
    path = save_vocabulary(vocab, tmp_path / "words.vocab")  # the name is kept as given
    assert path == tmp_path / "words.vocab" and path.is_file()
    back = load_vocabulary(path)
    assert np.array_equal(back.centers, vocab.centers) and back.metadata == vocab.metadata


def test_bad_vocabulary_files_name_the_file(tmp_path):
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip at all")
    with pytest.raises(VocabularyError, match="garbage.npz"):
        load_vocabulary(garbage)
    with pytest.raises(VocabularyError, match="missing.npz: no such file"):
        load_vocabulary(tmp_path / "missing.npz")
    npy = tmp_path / "array.npy"
    np.save(npy, np.zeros((4, 128)))
    with pytest.raises(VocabularyError, match="array.npy"):
        load_vocabulary(npy)
    other = tmp_path / "other.npz"
    np.savez(other, centers=np.zeros((4, 128)))
    with pytest.raises(VocabularyError, match=r"other.npz: not a vocabulary, missing"):
        load_vocabulary(other)
    old = tmp_path / "old.npz"
    np.savez(old, version=0, centers=np.zeros((4, 128)), metadata="{}")
    with pytest.raises(VocabularyError, match="old.npz: vocabulary version 0"):
        load_vocabulary(old)
    wrong = tmp_path / "wrong.npz"
    np.savez(wrong, version=1, centers=np.zeros((4, 64)), metadata="{}")
    with pytest.raises(VocabularyError, match=r"wrong.npz: centers must be"):
        load_vocabulary(wrong)


def test_recall_at_1():
    assert recall_at_1(np.array([0, 1, 5, 3]), np.array([0, 1, 2, 3])) == 0.75
    with pytest.raises(ValueError):
        recall_at_1(np.array([0, 1]), np.array([0, 1, 2]))
    with pytest.raises(ValueError):
        recall_at_1(np.array([]), np.array([]))


def test_features_empty_is_well_shaped():
    e = Features.empty()
    assert len(e) == 0 and e.descriptors.shape == (0, 128)
