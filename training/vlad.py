"""The place-recognition vocabulary (estimated perception): k-means over RootSIFT from the
teach runs of version-2 training scenes, at both camera heights, shipped in `weights/vlad/`.

    intentreact train vlad [--seeds 0-39] [--k 64]      # weights/vlad/vocabulary.npz + record
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from services.perception.estimated.features import extract_rootsift
from services.perception.estimated.vlad import save_vocabulary, train_vocabulary
from shared.conventions import training_seeds

VOCABULARY_FILE = "vocabulary.npz"
RECORD_FILE = "vocabulary_record.json"
ROBOT_CAMERA_HEIGHT = 0.4
PER_IMAGE = 200  # descriptors kept per image (strongest first), so no image dominates


def teach_images(seed: int, heights=(None, ROBOT_CAMERA_HEIGHT)) -> list[np.ndarray]:
    """RGB frames along the first imitate teach run of version-2 scene `seed`, at the mapping
    camera height and the robot's."""
    from services.sim.traversal import imitate_teach_runs

    _scene, runs = imitate_teach_runs(seed, 2, heights)
    return [im for trav in runs for im in trav.rgb]


def run(seeds: str = "0-39", k: int = 64, out_dir: str = "weights/vlad", seed: int = 0) -> dict:
    scenes = training_seeds(seeds)  # refuses evaluation scenes
    t0 = time.perf_counter()
    chunks, images = [], 0
    for s in tqdm(scenes, desc="teach runs", unit="scene"):
        for im in teach_images(s):
            f = extract_rootsift(im, max_features=PER_IMAGE)
            chunks.append(f.descriptors)
            images += 1
    desc = np.concatenate(chunks)
    vocab = train_vocabulary(desc, k=k, seed=seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    meta = {
        **vocab.metadata,
        "scene_version": 2,
        "seeds": seeds,
        "images": images,
        "descriptors_extracted": int(len(desc)),
        "per_image": PER_IMAGE,
        "camera_heights": [1.3, ROBOT_CAMERA_HEIGHT],
        "minutes": round((time.perf_counter() - t0) / 60, 2),
    }
    save_vocabulary(type(vocab)(vocab.centers, meta), out / VOCABULARY_FILE)
    (out / RECORD_FILE).write_text(json.dumps(meta, indent=1))
    return meta
