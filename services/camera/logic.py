"""Camera logic (no Zenoh): each tick reads the next image of an OpenCV capture (device or
video file) and publishes it as a `CameraFrame` with the aligned depth, instances and pose of
that frame index.

Missing depth: the message needs a depth image, and a robot must never drive on an image
with none. Frames without depth carry zeros (no return in any pixel); the safety layer
treats a frame with no valid depth pixel as no free space and stops (reason `no_depth`).
`stats.extra.depth` says "none" and the first such frame is logged.

Opening and reading happen on ticks, so `build()` stays cheap for `intentreact graph`; a
device that fails to open is retried once a second, every failure counted and logged once."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import cv2
import numpy as np

from services.camera.config import CameraConfig
from shared import keys
from shared.messages import CameraFrame, Message
from shared.service import Logic, Reject

log = logging.getLogger("intentreact.camera")

Out = list[tuple[str, Message]]
RETRY_S = 1.0


def default_intrinsics(width: int, height: int, hfov_deg: float) -> tuple[float, ...]:
    """Square pixels, principal point at the centre (the simulator's convention)."""
    f = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
    return (f, f, (width - 1) / 2, (height - 1) / 2)


class Sequence:
    """Per-frame arrays from a folder of .png/.npy files (sorted by name) or one .npy stack."""

    def __init__(self, path: str, what: str) -> None:
        p = Path(path)
        self.what = what
        self._stack: np.ndarray | None = None
        self._files: list[Path] = []
        if p.is_dir():
            self._files = sorted(f for f in p.iterdir() if f.suffix.lower() in (".png", ".npy"))
            if not self._files:
                raise ValueError(f"{what} folder {p} holds no .png or .npy files")
        elif p.suffix.lower() == ".npy" and p.is_file():
            self._stack = np.load(p, allow_pickle=False, mmap_mode="r")
        else:
            raise ValueError(f"{what} path {p}: not a folder of .png/.npy files nor a .npy file")

    def __len__(self) -> int:
        return len(self._stack) if self._stack is not None else len(self._files)

    def get(self, i: int) -> np.ndarray:
        if self._stack is not None:
            return np.asarray(self._stack[i])
        f = self._files[i]
        if f.suffix.lower() == ".npy":
            return np.load(f, allow_pickle=False)
        img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise ValueError(f"{self.what} image {f} does not decode")
        return img


def open_capture(source: str) -> cv2.VideoCapture:
    cap = cv2.VideoCapture(int(source)) if source.isdigit() else cv2.VideoCapture(source)
    if not cap.isOpened():
        cap.release()
        kind = "device" if source.isdigit() else "video file"
        raise ValueError(f"cannot open {kind} {source!r}")
    return cap


class CameraLogic(Logic):
    inputs = {}
    outputs = {keys.FRAME: CameraFrame}

    def __init__(self, cfg: CameraConfig) -> None:
        self.cfg = cfg
        self.tick_hz = cfg.rate_hz
        self.size = (cfg.width, cfg.height)
        self.intrinsics = tuple(
            float(v)
            for v in (cfg.intrinsics or default_intrinsics(cfg.width, cfg.height, cfg.hfov_deg))
        )
        self.is_file = not cfg.source.isdigit()
        self.cap: cv2.VideoCapture | None = None
        self.depth: Sequence | None = None
        self.instances: Sequence | None = None
        self.poses: np.ndarray | None = None
        self._opened = False
        self._next_open = -math.inf
        self.index = 0  # frame index within the file (aligns the sequences)
        self.seq = 0
        self.ended = False
        self.read_failed = 0
        self.no_depth = 0
        self._warned_depth = False

    # -- opening ----------------------------------------------------------------------------
    def _open(self, now: float) -> None:
        if now < self._next_open:
            raise Reject("open_failed", "waiting to retry")
        self._next_open = now + RETRY_S
        try:
            if self.depth is None and self.cfg.depth_path:
                self.depth = Sequence(self.cfg.depth_path, "depth")
            if self.instances is None and self.cfg.instances_path:
                self.instances = Sequence(self.cfg.instances_path, "instances")
            if self.poses is None and self.cfg.poses_path:
                poses = np.load(self.cfg.poses_path, allow_pickle=False).astype(np.float64)
                if poses.ndim != 2 or poses.shape[1] != 3:
                    raise ValueError(
                        f"poses {self.cfg.poses_path}: shape {poses.shape}, need (T, 3)"
                    )
                self.poses = poses
            self.cap = open_capture(self.cfg.source)
        except (OSError, ValueError) as e:
            raise Reject("open_failed", str(e)) from e
        self._opened = True
        log.info(
            "service=camera source=%s size=%dx%d rate=%.1fHz depth=%s",
            self.cfg.source,
            *self.size,
            self.cfg.rate_hz,
            self.cfg.depth_path or "none (zeros: safety stops)",
        )

    # -- per tick ---------------------------------------------------------------------------
    def tick(self, now: float) -> Out:
        if self.ended:
            return []
        if not self._opened:
            self._open(now)
        ok, bgr = self.cap.read()
        if not ok and self.is_file and self.cfg.loop and self.index > 0:
            self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            self.index = 0
            ok, bgr = self.cap.read()
        if not ok:
            if self.is_file:
                self.ended = True
                log.info("service=camera end of %s after %d frames", self.cfg.source, self.index)
                return []
            self.read_failed += 1
            raise Reject("read_failed", f"device {self.cfg.source} returned no image")
        stamp = now  # the image exists now; every later stage copies this stamp
        i = self.index
        self.index += 1
        rgb = cv2.cvtColor(
            cv2.resize(bgr, self.size, interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB
        )
        frame = CameraFrame(
            seq=self.seq,
            stamp=stamp,
            rgb=rgb if self.cfg.send_rgb else None,
            depth=self._depth(i),
            instances=self._instances(i),
            intrinsics=self.intrinsics,
            camera_height=self.cfg.camera_height,
            pose=self._pose(i),
            episode_id=f"camera-{self.cfg.source}",
        )
        self.seq += 1
        return [(keys.FRAME, frame)]

    def _aligned(self, seqn: Sequence | None, i: int) -> np.ndarray | None:
        if seqn is None or i >= len(seqn):
            return None
        return cv2.resize(seqn.get(i), self.size, interpolation=cv2.INTER_NEAREST)

    def _depth(self, i: int) -> np.ndarray:
        d = self._aligned(self.depth, i)
        if d is None:
            self.no_depth += 1
            if not self._warned_depth:
                self._warned_depth = True
                log.warning(
                    "service=camera frame=%d has no depth: publishing zeros (safety: no free space)",
                    i,
                )
            return np.zeros(self.size[::-1], np.float32)
        if d.dtype == np.uint16 or np.issubdtype(d.dtype, np.integer):
            return d.astype(np.float32) * np.float32(self.cfg.depth_scale)
        return d.astype(np.float32)

    def _instances(self, i: int) -> np.ndarray | None:
        """The aligned instance image, None without one (a camera knows no object ids)."""
        m = self._aligned(self.instances, i)
        return None if m is None else m.astype(np.int32)

    def _pose(self, i: int) -> tuple[float, float, float] | None:
        if self.poses is None or i >= len(self.poses):
            return None
        return tuple(float(v) for v in self.poses[i])

    def stats_extra(self) -> dict:
        return {
            "source": self.cfg.source,
            "frames": self.seq,
            "ended": self.ended,
            "read_failed": self.read_failed,
            "depth": "none" if self.depth is None else "sequence",
            "frames_without_depth": self.no_depth,
        }
