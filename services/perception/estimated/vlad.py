"""Place recognition with VLAD over RootSIFT (stand-in for NetVLAD).

VLAD (Jegou et al. 2010): sum, per visual word, the residuals of the descriptors assigned to
it. Normalisation as in "All about VLAD" (Arandjelovic & Zisserman 2013): intra-normalisation
(each word's residual to unit L2, so bursty words do not dominate), then signed square root,
then global L2, so cosine similarity is a dot product. The top candidates by similarity are
re-ranked by the number of essential-matrix inliers against the query.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from services.perception.estimated.features import (
    DESCRIPTOR_DIM,
    Features,
    Intrinsics,
    Verification,
    verified_matches,
)

VOCABULARY_VERSION = 1


class VocabularyError(ValueError):
    """A vocabulary file that cannot be used; the message names the file."""


@dataclass(frozen=True)
class Vocabulary:
    centers: np.ndarray  # (K, 128) float32 visual words
    metadata: dict[str, Any] = field(default_factory=dict)  # JSON-serialisable

    @property
    def k(self) -> int:
        return int(self.centers.shape[0])


# Assignment and sums avoid numpy's BLAS on purpose: small threaded GEMMs on a busy 2-core
# host measured 40 ms where one thread takes 0.3 ms, and only OpenCV's threads are set here.


def _assign(x: np.ndarray, centers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest word of each (N, D) row: (N,) int64 index and (N,) float32 L2 distance."""
    found = cv2.BFMatcher(cv2.NORM_L2).match(x, centers)
    assign = np.array([m.trainIdx for m in found], np.int64)
    dist = np.array([m.distance for m in found], np.float32)
    return assign, dist


def _word_sums(x: np.ndarray, assign: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Per word: (K, D) sum of the (N, D) rows assigned to it and (K,) their count."""
    counts = np.bincount(assign, minlength=k)
    sums = np.zeros((k, x.shape[1]), np.float32)
    used = counts > 0
    if used.any():
        starts = np.cumsum(counts) - counts
        sums[used] = np.add.reduceat(x[np.argsort(assign, kind="stable")], starts[used], axis=0)
    return sums, counts


def train_vocabulary(
    descriptors: np.ndarray,
    k: int = 64,
    seed: int = 0,
    iterations: int = 25,
    max_samples: int = 50_000,
) -> Vocabulary:
    """k-means (k-means++ seeding, Lloyd iterations) over (N, 128) descriptors.

    Deterministic for a seed: a numpy Generator drives the subsampling, the seeding and the
    reseeding of empty words (OpenCV's kmeans draws from a global, per-thread RNG).
    """
    x = np.ascontiguousarray(descriptors, np.float32)
    if x.ndim != 2 or x.shape[1] != DESCRIPTOR_DIM:
        raise ValueError(f"descriptors must be (N, {DESCRIPTOR_DIM}), got {x.shape}")
    if len(x) < k:
        raise ValueError(f"{len(x)} descriptors cannot make {k} words")
    rng = np.random.default_rng(seed)
    if len(x) > max_samples:
        x = x[rng.choice(len(x), max_samples, replace=False)]
    centers = np.empty((k, x.shape[1]), np.float32)
    centers[0] = x[rng.integers(len(x))]
    d2 = ((x - centers[0]) ** 2).sum(1)  # (N,) squared distance to the nearest chosen word
    for j in range(1, k):
        # k-means++: the next word is drawn in proportion to that squared distance.
        p = d2 / d2.sum() if d2.sum() > 0 else None
        centers[j] = x[rng.choice(len(x), p=p)]
        d2 = np.minimum(d2, ((x - centers[j]) ** 2).sum(1))
    for _ in range(iterations):
        assign, dist = _assign(x, centers)
        sums, counts = _word_sums(x, assign, k)
        new = centers.copy()
        filled = counts > 0
        new[filled] = sums[filled] / counts[filled, None]
        # An empty word restarts at the descriptor worst served by its word.
        far = np.argsort(-dist, kind="stable")
        new[~filled] = x[far[: int((~filled).sum())]]
        if np.array_equal(new, centers):
            break
        centers = new
    return Vocabulary(centers, {"k": k, "seed": seed, "num_descriptors": int(len(x))})


def vlad_encode(vocab: Vocabulary, descriptors: np.ndarray) -> np.ndarray:
    """(K * 128,) float32 VLAD vector of (N, 128) descriptors; all zeros when N = 0."""
    c = vocab.centers
    out = np.zeros(c.shape, np.float32)  # (K, D)
    x = np.ascontiguousarray(descriptors, np.float32)
    if len(x):
        sums, counts = _word_sums(x, _assign(x, c)[0], len(c))
        out = sums - counts[:, None] * c  # (K, D) summed residuals
        norms = np.linalg.norm(out, axis=1, keepdims=True)
        out = np.divide(out, norms, out=np.zeros_like(out), where=norms > 0)
        out = np.sign(out) * np.sqrt(np.abs(out))
        total = np.linalg.norm(out)
        if total > 0:
            out /= total
    return out.ravel()


def save_vocabulary(vocab: Vocabulary, path: str | Path) -> Path:
    """Write `vocab` to `path` (exactly that name) as .npz with version and JSON metadata."""
    path = Path(path)
    with path.open("wb") as f:
        np.savez(
            f,
            version=np.int64(VOCABULARY_VERSION),
            centers=vocab.centers.astype(np.float32),
            metadata=np.str_(json.dumps(vocab.metadata, sort_keys=True)),
        )
    return path


def load_vocabulary(path: str | Path) -> Vocabulary:
    """Read a vocabulary written by save_vocabulary; VocabularyError on anything else."""
    path = Path(path)
    try:
        loaded = np.load(path, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):
            raise VocabularyError(f"{path}: a single .npy array, not an .npz vocabulary")
        with loaded:
            arrays = {name: loaded[name] for name in loaded.files}
    except VocabularyError:
        raise
    except FileNotFoundError:
        raise VocabularyError(f"{path}: no such file") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise VocabularyError(f"{path}: not a readable .npz file ({e})") from e
    missing = {"version", "centers", "metadata"} - set(arrays)
    if missing:
        raise VocabularyError(f"{path}: not a vocabulary, missing {sorted(missing)}")
    try:
        version = int(arrays["version"])
        metadata = json.loads(str(arrays["metadata"]))
    except (TypeError, ValueError) as e:
        raise VocabularyError(f"{path}: bad version or metadata ({e})") from e
    centers = arrays["centers"]
    if version != VOCABULARY_VERSION:
        raise VocabularyError(
            f"{path}: vocabulary version {version}, this code reads {VOCABULARY_VERSION}"
        )
    if centers.ndim != 2 or centers.shape[1] != DESCRIPTOR_DIM or len(centers) == 0:
        raise VocabularyError(f"{path}: centers must be (K, {DESCRIPTOR_DIM}), got {centers.shape}")
    return Vocabulary(np.ascontiguousarray(centers, np.float32), metadata)


@dataclass(frozen=True)
class PlaceMatch:
    best: int  # map image index after re-ranking; -1 for an empty index
    candidates: np.ndarray  # (C,) int64 map image indices, re-ranked order
    similarities: np.ndarray  # (C,) float32 cosine similarity of each candidate
    inliers: np.ndarray  # (C,) int64 verified inliers (0 beyond the re-ranked ones)
    # map image -> (candidate pairs, their check) of each re-ranked image, for reuse
    checks: dict[int, tuple[np.ndarray, Verification]] = field(default_factory=dict)


class PlaceIndex:
    """VLAD vectors and features of the map images; top-k search + geometric re-ranking."""

    def __init__(self, vocab: Vocabulary, intrinsics: Intrinsics, rerank: int = 5) -> None:
        self.vocab = vocab
        self.intrinsics = intrinsics
        self.rerank = rerank
        self._features: list[Features] = []
        self._vectors: list[np.ndarray] = []
        self._matrix: np.ndarray | None = None  # (M, K*128), rebuilt after add()

    def __len__(self) -> int:
        return len(self._features)

    def add(self, features: Features) -> int:
        """Add a map image; returns its index."""
        self._features.append(features)
        self._vectors.append(vlad_encode(self.vocab, features.descriptors))
        self._matrix = None
        return len(self._features) - 1

    def search(self, vector: np.ndarray, top_k: int = 5) -> tuple[np.ndarray, np.ndarray]:
        """Top-k map images by cosine similarity to a (K*128,) VLAD vector (unit norm, so a
        dot product): (k,) indices and (k,) similarities, most similar first."""
        if self._matrix is None:
            self._matrix = np.stack(self._vectors) if self._vectors else np.zeros((0, vector.size))
        sims = self._matrix @ vector  # (M,)
        top = np.argsort(-sims, kind="stable")[:top_k]
        return top.astype(np.int64), sims[top].astype(np.float32)

    def query(self, features: Features, top_k: int = 5) -> PlaceMatch:
        """Localise a query image: top_k by VLAD, the first `rerank` of them re-ranked by
        essential-matrix inliers (ties keep the similarity order)."""
        idx, sims = self.search(vlad_encode(self.vocab, features.descriptors), top_k)
        inliers = np.zeros(idx.size, np.int64)
        checks: dict[int, tuple[np.ndarray, Verification]] = {}
        for j in range(min(self.rerank, idx.size)):
            image = int(idx[j])
            checks[image] = verified_matches(self._features[image], features, self.intrinsics)
            inliers[j] = checks[image][1].num_inliers
        order = np.lexsort((np.arange(idx.size), -inliers))
        best = int(idx[order[0]]) if idx.size else -1
        return PlaceMatch(best, idx[order], sims[order], inliers[order], checks)


def recall_at_1(predicted: np.ndarray, true: np.ndarray) -> float:
    """Fraction of queries whose predicted map image is the true one."""
    p, t = np.asarray(predicted), np.asarray(true)
    if p.shape != t.shape or p.size == 0:
        raise ValueError(f"need two equal, non-empty index arrays, got {p.shape} and {t.shape}")
    return float(np.mean(p == t))
