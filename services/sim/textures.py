"""Numpy-made textures for version 2 scenes, handed to MuJoCo in memory as PNG assets.

Flat-shaded surfaces give a feature matcher almost nothing to hold on to; sharp-edged blobs
and rectangles give corners and edges at every scale. Every wall segment gets a texture of its
own, while floors, ceilings and furniture draw from a fixed bank of BANK_SIZE patterns: unique
patterns on every object would make associating features between views unrealistically easy.
"""

from __future__ import annotations

import struct
import zlib
from functools import lru_cache

import cv2
import numpy as np

TEX_SIZE = 256
BANK_SIZE = 16
UNIQUE_PREFIX = "wtex"  # texture names "wtex<instance id>": one per wall segment
BANK_PREFIX = "btex"  # "btex<k>", k < BANK_SIZE


def png_bytes(rgb: np.ndarray) -> bytes:
    """Minimal PNG encoder (8-bit RGB, no filtering): keeps the textures in memory, no files."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"png_bytes wants (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    h, w, _ = rgb.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rgb.reshape(h, w * 3)], axis=1)

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw.tobytes(), 1))
        + chunk(b"IEND", b"")
    )


def pattern(
    rng: np.random.Generator, base: np.ndarray, n_shapes: int, spread: np.ndarray
) -> np.ndarray:
    """(TEX_SIZE, TEX_SIZE, 3) uint8: `base` colour under n sharp rectangles and ellipses whose
    colours lie within `spread` (per channel, 0..1) of it, large ones first so small ones stay
    visible. All random draws happen up front, in arrays."""
    n = TEX_SIZE
    img = np.empty((n, n, 3), np.uint8)
    img[:] = np.round(base * 255.0).astype(np.uint8)
    radii = np.sort(rng.uniform(4.0, 48.0, n_shapes))[::-1]
    centres = rng.uniform(0, n, (n_shapes, 2))
    aspect = rng.uniform(0.4, 1.6, n_shapes)
    rect = rng.random(n_shapes) < 0.5
    shade = rng.uniform(-1.0, 1.0, (n_shapes, 1))  # mostly lighter / darker, a little hue
    hue = rng.uniform(-1.0, 1.0, (n_shapes, 3))
    colours = np.clip(base + spread * (0.7 * shade + 0.3 * hue), 0.0, 1.0)
    colours = np.round(colours * 255.0).astype(np.uint8)
    # plain Python numbers: numpy scalars made the loop cost more than the drawing
    shapes = zip(
        radii.tolist(),
        centres.tolist(),
        aspect.tolist(),
        rect.tolist(),
        colours.tolist(),
        strict=True,
    )
    for r, (cx, cy), a, is_rect, c in shapes:
        rx, ry, x, y = int(r), int(r * a), int(cx), int(cy)
        if is_rect:
            cv2.rectangle(img, (x - rx, y - ry), (x + rx, y + ry), c, -1)
        else:  # LINE_8: hard edges, no anti-aliasing
            cv2.ellipse(img, (x, y), (rx, ry), 0.0, 0.0, 360.0, c, -1, cv2.LINE_8)
    return img


def wall_texture(seed: int, instance_id: int) -> np.ndarray:
    """The one texture of wall segment `instance_id` in scene `seed`: a light, muted wallpaper."""
    rng = np.random.default_rng([seed, instance_id, 1])
    base = rng.uniform(0.62, 0.9, 3).astype(np.float32)
    base = 0.6 * base + 0.4 * base.mean()  # muted, as painted walls and wallpaper are
    return pattern(rng, base, int(rng.integers(35, 55)), np.array([0.3, 0.3, 0.3], np.float32))


@lru_cache(maxsize=BANK_SIZE)
def bank_texture(k: int) -> np.ndarray:
    """Bank pattern k: a mid-grey design that geom colours tint (the same for every scene)."""
    if not 0 <= k < BANK_SIZE:
        raise ValueError(f"bank texture index {k} outside 0..{BANK_SIZE - 1}")
    rng = np.random.default_rng([k, 2])
    base = np.full(3, rng.uniform(0.5, 0.8), np.float32) + rng.uniform(-0.05, 0.05, 3)
    return pattern(
        rng,
        base.astype(np.float32),
        int(rng.integers(50, 90)),
        np.array([0.35, 0.33, 0.3], np.float32),
    )


@lru_cache(maxsize=BANK_SIZE)
def _bank_png(k: int) -> bytes:
    return png_bytes(bank_texture(k))


@lru_cache(maxsize=2048)
def _wall_png(seed: int, instance_id: int) -> bytes:
    """Cached as PNG (~7 kB, not the 196 kB image): a scene is often loaded again."""
    return png_bytes(wall_texture(seed, instance_id))


def bank_index(seed: int, instance_id: int, salt: int = 0) -> int:
    """Which bank pattern instance `instance_id` of scene `seed` wears (salt: floor vs ceiling)."""
    return int(np.random.default_rng([seed, instance_id, salt, 3]).integers(BANK_SIZE))


def texture_assets(seed: int, texture_names: set[str]) -> dict[str, bytes]:
    """PNG bytes for every texture name a version 2 MJCF refers to ("<name>.png" files)."""
    assets: dict[str, bytes] = {}
    for name in sorted(texture_names):
        if name.startswith(UNIQUE_PREFIX):
            png = _wall_png(seed, int(name[len(UNIQUE_PREFIX) :]))
        elif name.startswith(BANK_PREFIX):
            png = _bank_png(int(name[len(BANK_PREFIX) :]))
        else:
            raise ValueError(
                f"texture {name!r} is neither {UNIQUE_PREFIX}<id> nor {BANK_PREFIX}<k>"
            )
        assets[f"{name}.png"] = png
    return assets
