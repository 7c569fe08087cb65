"""The RootSIFT features of a map's images, in a file beside the map (`<map>.features.npz`):
the map file holds masks and poses, not pixels, and estimated perception needs the map
images' features to localise and to associate the robot's masks with map nodes."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from services.perception.estimated.features import DESCRIPTOR_DIM, Features, extract_rootsift
from shared.mapfile import replacing
from shared.topomap import MapError

SUFFIX = ".features.npz"
FORMAT = "intentreact-map-features-1"
# SIFT contrast threshold at run time, for the map images and the robot's frames alike. On
# validation scenes 900-901 (robot-height queries 0.2 m and 17 deg off the teach poses) the
# default 0.04 found 113-192 keypoints and >= 15 verified matches with the nearest map image
# in 18-62 % of queries; 0.02 found 282-423 and 88-100 %, for 20 ms instead of 12-13 ms.
CONTRAST = 0.02


def image_features(images: Iterable[np.ndarray]) -> list[Features]:
    """RootSIFT of each image at the run-time contrast threshold."""
    return [extract_rootsift(im, contrast_threshold=CONTRAST) for im in images]


def features_path(map_path: str | Path) -> Path:
    p = Path(map_path)
    return p.with_name(p.name + SUFFIX)


def save_map_features(features: Sequence[Features], map_path: str | Path) -> Path:
    """Write every map image's features next to `map_path`; returns the file written."""
    out = features_path(map_path)
    counts = np.array([len(f) for f in features], np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    kp = [f.keypoints for f in features] or [np.zeros((0, 2), np.float32)]
    desc = [f.descriptors for f in features] or [np.zeros((0, DESCRIPTOR_DIM), np.float32)]
    with replacing(out, ".tmp.npz") as tmp:  # numpy names what it writes *.npz
        np.savez_compressed(
            tmp,
            format=np.array(FORMAT),
            offsets=offsets,
            keypoints=np.concatenate(kp).astype(np.float32),
            # RootSIFT entries lie in [0, 1]: float16 keeps matching unchanged at half the size
            descriptors=np.concatenate(desc).astype(np.float16),
        )
    return out


def load_map_features(map_path: str | Path, num_images: int) -> list[Features]:
    """The features of the `num_images` images of the map at `map_path`; MapError naming the
    file and the fix when it is missing or does not fit the map."""
    path = features_path(map_path)
    if not path.is_file():
        raise MapError(
            f"{path} not found: estimated perception needs the map images' features; build "
            f"the map with `intentreact map build --perception estimated`"
        )
    try:
        with np.load(path, allow_pickle=False) as z:
            fmt = str(z["format"])
            offsets, kp, desc = z["offsets"], z["keypoints"], z["descriptors"]
    except (OSError, KeyError, ValueError) as e:
        raise MapError(f"{path}: not a map feature file ({e})") from e
    if fmt != FORMAT:
        raise MapError(f"{path}: format {fmt!r}, expected {FORMAT!r}")
    if offsets.shape != (num_images + 1,) or offsets[-1] != len(kp) or len(kp) != len(desc):
        raise MapError(
            f"{path}: features of {offsets.size - 1} images ({len(kp)} keypoints) for a map "
            f"of {num_images} images; rebuild the map"
        )
    desc = desc.astype(np.float32)
    return [
        Features(kp[offsets[i] : offsets[i + 1]], desc[offsets[i] : offsets[i + 1]])
        for i in range(num_images)
    ]
