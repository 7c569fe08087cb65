"""`intentreact teach record`: the teach run of a real robot. While the operator drives
(teleop), camera frames are kept about every 0.4 m of path travelled by the frame's pose —
the simulator's teach-run spacing (services/sim/traversal.py frame_poses: cumulative path
length, one frame per multiple of the spacing, the last frame kept) — and written as a
`shared.traversal` file for `intentreact map build`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shared.messages import CameraFrame
from shared.traversal import Traversal

FRAME_SPACING = 0.4  # metres, as the simulator's teach runs


@dataclass
class TeachRun:
    spacing: float = FRAME_SPACING
    frames: list[CameraFrame] = field(default_factory=list)
    travelled: float = 0.0  # path length of the poses seen so far
    seen: int = 0
    skipped_shape: int = 0  # frames of another size than the first (camera changed)
    _last_pose: tuple[float, float, float] | None = None
    _last_frame: CameraFrame | None = None
    _next_keep: float = 0.0

    def add(self, frame: CameraFrame) -> bool:
        """Feed every frame; returns True when this one is kept."""
        self.seen += 1
        if frame.pose is None or frame.instances is None:
            raise ValueError(
                f"frame {frame.seq} has no pose or no instance ids: a teach run is recorded "
                "from a camera with truth (IR_SIM_SEND_TRUTH=true, or the camera service's "
                "poses and instances files)"
            )
        if self.frames and frame.depth.shape != self.frames[0].depth.shape:
            self.skipped_shape += 1
            return False
        if self._last_pose is not None:
            self.travelled += math.hypot(
                frame.pose[0] - self._last_pose[0], frame.pose[1] - self._last_pose[1]
            )
        self._last_pose = frame.pose
        self._last_frame = frame
        if self.travelled >= self._next_keep:
            self.frames.append(frame)
            self._next_keep = (math.floor(self.travelled / self.spacing) + 1) * self.spacing
            return True
        return False

    def traversal(self, scene_seed: int = -1) -> Traversal:
        """The kept frames plus the last one seen (the end of the route)."""
        frames = list(self.frames)
        if self._last_frame is not None and (not frames or frames[-1] is not self._last_frame):
            frames.append(self._last_frame)
        if not frames:
            raise ValueError("no camera frames were received: is the camera publishing?")
        f0 = frames[0]
        h, w = f0.depth.shape
        return Traversal(
            rgb=np.stack(
                [f.rgb if f.rgb is not None else np.zeros((h, w, 3), np.uint8) for f in frames]
            ),
            depth=np.stack([f.depth for f in frames]).astype(np.float32),
            instances=np.stack([f.instances for f in frames]).astype(np.int32),
            poses=np.array([f.pose for f in frames], np.float64),
            intrinsics=np.asarray(f0.intrinsics, np.float64),
            camera_height=float(f0.camera_height),
            scene_seed=scene_seed,
        )
