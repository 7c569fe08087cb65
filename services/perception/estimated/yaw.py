"""Relative yaw between a map image and the robot image, and the bearing-based fallback; the
robot's offset from a map image (PnP with the frame's depth, `relative_position`).

Convention: yaw is the robot camera's heading minus the map camera's heading, counter-clockwise
positive (the robot turned left of the map view => positive). With OpenCV camera axes (x right,
y down, z forward) a counter-clockwise turn of the robot about "up" (= camera -y) is the point
transform x_robot = R_y(yaw) x_map: points in front move to the right in the image.

Estimation from correspondences (map pixel, robot pixel):
- essential matrix with USAC MAGSAC++, accepted only with >= min_inliers inliers (15 by
  default: over 15 textured map-to-robot pairs in the simulator the one pair beyond 2 deg of
  error had 8 inliers);
- low-parallax check: a pure rotation (or a translation tiny against the scene depth) makes
  the essential matrix degenerate (any epipole fits, the cheirality test that picks R out of
  the twisted pair sees points at infinity). We then fit a homography to the inliers; when it
  explains them and K^-1 H K is a scaled rotation (equal singular values), the rotation is read
  from the homography instead (method "rotation"). When the homography explains them but is
  no rotation, the scene is one plane: E then has two exact solutions, so are the plane's
  decompositions; we answer only when those agree (method "plane"), else reject. Otherwise
  recoverPose decomposes E (method "essential").
- the rotation must be (almost) about the vertical axis: the robot drives on flat ground, a
  large pitch/roll residual means a wrong decomposition and the estimate is rejected.
- between the two regimes (parallax of 1-3 px, e.g. 5 cm of travel at 2-10 m depth) neither
  model is well conditioned: the result is mostly a rejection (measured on synthetic points:
  no accepted yaw off by more than 1 deg).

Fallback (yaw rejected, or its offset drifting): compare the bearing of the current subgoal
seen in the image with the bearing predicted from the map geometry and keep an exponential
moving estimate of the yaw offset (YawOffsetCalibrator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from services.perception.estimated.features import (
    Features,
    Intrinsics,
    Verification,
    camera_matrix,
    match_features,
    matched_points,
    verify_essential,
)
from shared.geometry import wrap_angle


def camera_rotation(yaw: float) -> np.ndarray:
    """(3, 3) point transform map camera -> robot camera for a counter-clockwise yaw (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def yaw_from_rotation(r: np.ndarray) -> float:
    """Yaw of the rotation about the camera y axis closest to (3, 3) `r` (robot convention)."""
    return math.atan2(r[0, 2] - r[2, 0], r[0, 0] + r[2, 2])


def tilt_of(r: np.ndarray, yaw: float) -> float:
    """Angle (rad) of what remains of `r` once the yaw rotation is taken out: pitch + roll."""
    res = r @ camera_rotation(yaw).T
    return math.acos(float(np.clip((np.trace(res) - 1) / 2, -1.0, 1.0)))


@dataclass(frozen=True)
class YawEstimate:
    accepted: bool
    yaw: float  # rad, robot convention; nan when rejected
    inliers: int  # essential-matrix inliers
    method: str  # "essential", "rotation", "plane" or "" when rejected
    reason: str = ""  # why it was rejected; empty when accepted


def _rejected(inliers: int, reason: str) -> YawEstimate:
    return YawEstimate(False, math.nan, inliers, "", reason)


def rotation_from_homography(
    h: np.ndarray, intrinsics: Intrinsics, max_anisotropy: float
) -> np.ndarray | None:
    """(3, 3) rotation R if H ~ K R K^-1, i.e. K^-1 H K has equal singular values within
    `max_anisotropy` (1 - s_min / s_max); None when the homography is not a pure rotation."""
    k = camera_matrix(intrinsics)
    m = np.linalg.inv(k) @ h @ k
    u, s, vt = np.linalg.svd(m)
    if s[0] <= 0 or 1 - s[2] / s[0] > max_anisotropy:
        return None
    r = u @ vt
    # H is known up to scale, sign included: a negative scale flips the determinant.
    return r if np.linalg.det(r) > 0 else -r


def plane_yaws(
    h: np.ndarray, p1: np.ndarray, p2: np.ndarray, intrinsics: Intrinsics
) -> list[float]:
    """Yaws of the decompositions of a plane-induced homography that keep the (n, 2) matched
    points in front of both cameras. A plane seen from two poses has up to two such
    decompositions and nothing in the points tells them apart."""
    k = camera_matrix(intrinsics)
    _n, rs, _ts, normals = cv2.decomposeHomographyMat(h, k)
    # The visibility filter wants normalised (K^-1) coordinates as float32 (N, 1, 2).
    n1 = cv2.undistortPoints(p1.reshape(-1, 1, 2), k, None).astype(np.float32)
    n2 = cv2.undistortPoints(p2.reshape(-1, 1, 2), k, None).astype(np.float32)
    keep = cv2.filterHomographyDecompByVisibleRefpoints(rs, normals, n1, n2)
    if keep is None:
        return []
    return [yaw_from_rotation(rs[int(i)]) for i in keep.ravel()]


def estimate_yaw(
    pts_map: np.ndarray,
    pts_robot: np.ndarray,
    intrinsics: Intrinsics,
    min_inliers: int = 15,
    threshold_px: float = 1.0,
    max_anisotropy: float = 0.01,
    max_tilt: float = math.radians(10.0),
    max_yaw: float = math.radians(90.0),
    plane_agreement: float = math.radians(2.0),
    plane_fraction: float = 0.9,
    verification: Verification | None = None,
) -> YawEstimate:
    """Yaw from (M, 2) matched pixels in the map image and in the robot image.

    verification: the essential-matrix check of exactly these points at `threshold_px`, when
    the caller already made it (it is not made again).

    max_anisotropy: how far from a scaled rotation K^-1 H K may be for the low-parallax path;
    0.01 bounds its yaw error from an unmodelled translation by about 0.01 rad.
    max_tilt, max_yaw: plausibility gates against a wrong decomposition of E (the twisted
    pair is a half turn about the baseline); two 120 deg views turned more than 90 deg apart
    share a sliver at most, so such a yaw is not believed.
    plane_agreement: how close the yaws of a planar scene's decompositions must be.
    plane_fraction: share of the inliers the homography must explain to call the scene planar.
    """
    ver = verification
    if ver is None:
        ver = verify_essential(pts_map, pts_robot, intrinsics, threshold_px)
    n = ver.num_inliers
    if ver.essential is None or n < min_inliers:
        return _rejected(n, f"{n} essential-matrix inliers < {min_inliers}")
    p1 = np.asarray(pts_map, np.float64)[ver.inliers]  # (n, 2)
    p2 = np.asarray(pts_robot, np.float64)[ver.inliers]
    # The homography's transfer error is 2-D where the epipolar error is 1-D, hence the wider
    # threshold. Parallax (depth spread + translation) leaves many inliers outside it; a
    # single plane seen after a translation fits it but fails the rotation test.
    h, hmask = cv2.findHomography(p1, p2, cv2.USAC_MAGSAC, 2 * threshold_px)
    r = None
    method = "rotation"
    explained = 0.0 if h is None or hmask is None else float(hmask.sum()) / n
    if explained >= 0.8:
        r = rotation_from_homography(h, intrinsics, max_anisotropy)
        # Enough off-plane inliers pin E down. Measured on synthetic textures (160 pairs
        # each): one plane had 93-100% of the inliers explained, two planes 65-100% (median
        # 86%); at 0.9 no accepted single-plane yaw was off by > 0.4 deg and two planes kept
        # the essential path's accuracy, where 0.95 let single planes through E (8 errors of
        # 4-6 deg) and 0.85 let a two-plane scene be read as one (a 6 deg error).
        if r is None and explained >= plane_fraction:
            # One plane after a translation: E is then ambiguous too (two exact solutions,
            # USAC returns either), so answer only when the plane's decompositions agree.
            yaws = plane_yaws(h, p1, p2, intrinsics)
            if not yaws or max(yaws) - min(yaws) > plane_agreement:
                shown = ", ".join(f"{math.degrees(y):.1f}" for y in yaws)
                return _rejected(n, f"planar scene, ambiguous yaw ({shown} deg)")
            r = camera_rotation(float(np.mean(yaws)))
            method = "plane"
    if r is None:
        method = "essential"
        good, r, _t, _mask = cv2.recoverPose(ver.essential, p1, p2, camera_matrix(intrinsics))
        if good < min_inliers:
            return _rejected(n, f"{good} points in front of both cameras < {min_inliers}")
    yaw = yaw_from_rotation(r)
    tilt = tilt_of(r, yaw)
    if tilt > max_tilt:
        return _rejected(
            n, f"pitch/roll {math.degrees(tilt):.1f} deg > {math.degrees(max_tilt):.1f}"
        )
    if abs(yaw) > max_yaw:
        return _rejected(n, f"|yaw| {math.degrees(yaw):.1f} deg > {math.degrees(max_yaw):.1f}")
    return YawEstimate(True, yaw, n, method)


def yaw_between(
    map_features: Features,
    robot_features: Features,
    intrinsics: Intrinsics,
    min_inliers: int = 15,
    ratio: float = 0.8,
) -> YawEstimate:
    """Match the two images' RootSIFT features and estimate the yaw from the matches."""
    pairs = match_features(map_features, robot_features, ratio)
    pm, pr = matched_points(map_features, robot_features, pairs)
    return estimate_yaw(pm, pr, intrinsics, min_inliers)


# --- fallback: yaw offset from the bearing of the current subgoal ---------------------------


def pixel_bearing(u: float, intrinsics: Intrinsics) -> float:
    """Bearing (rad, left positive) of image column u from the optical axis."""
    fx, _fy, cx, _cy = intrinsics
    return math.atan2(-(u - cx), fx)


def mask_bearing(mask: np.ndarray, intrinsics: Intrinsics) -> float | None:
    """Bearing of the centroid column of the nonzero pixels of an (H, W) mask; None if empty."""
    cols = np.nonzero(mask)[1]
    if cols.size == 0:
        return None
    return pixel_bearing(float(cols.mean()), intrinsics)


def predicted_bearing(
    robot_xy: tuple[float, float], robot_yaw: float, target_xy: tuple[float, float]
) -> float:
    """Bearing (rad, left positive) of a world point from a robot pose (map geometry)."""
    dx, dy = target_xy[0] - robot_xy[0], target_xy[1] - robot_xy[1]
    return wrap_angle(math.atan2(dy, dx) - robot_yaw)


class YawOffsetCalibrator:
    """Exponential moving estimate of the error of the robot's yaw estimate.

    If the true yaw is the estimate + d, a subgoal predicted at bearing p (from the
    uncorrected estimate) is observed at p - d, so each observation gives the sample
    d = p - observed. The first sample initialises the offset; later ones move it by `alpha`
    of the (wrapped) innovation. Innovations beyond `gate` are taken for mis-associated
    subgoals and skipped, unless `max_rejects` arrive in a row: then the offset itself is
    stale and restarts from the newest sample.
    """

    def __init__(self, alpha: float = 0.2, gate: float = math.radians(30.0), max_rejects: int = 5):
        if not 0 < alpha <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {alpha}")
        self.alpha = alpha
        self.gate = gate
        self.max_rejects = max_rejects
        self.offset = 0.0
        self.samples = 0
        self._rejects = 0

    def update(self, observed: float, predicted: float) -> bool:
        """Feed one (observed, predicted) bearing pair (rad); True if it moved the offset."""
        sample = wrap_angle(predicted - observed)
        innovation = wrap_angle(sample - self.offset)
        if self.samples and abs(innovation) > self.gate:
            self._rejects += 1
            if self._rejects < self.max_rejects:
                return False
            self.samples = 0
        self._rejects = 0
        self.offset = (
            sample if self.samples == 0 else wrap_angle(self.offset + self.alpha * innovation)
        )
        self.samples += 1
        return True

    def corrected(self, yaw: float) -> float:
        """The robot yaw estimate with the current offset applied."""
        return wrap_angle(yaw + self.offset)


@dataclass(frozen=True)
class Offset:
    """The robot camera's position in the map camera's frame: metres to its right and ahead
    (ground plane), from PnP on verified matches with the robot frame's depth."""

    accepted: bool
    right: float
    forward: float
    inliers: int
    reason: str = ""


def relative_position(
    pm: np.ndarray,
    pf: np.ndarray,
    depth: np.ndarray,
    intrinsics_robot: Intrinsics,
    intrinsics_map: Intrinsics,
    min_inliers: int = 15,
    max_offset: float = 3.0,
    depth_range: tuple[float, float] = (0.2, 8.0),
    drop: float | None = None,
    max_drop_error: float = 0.15,
    max_tilt_deg: float = 5.0,
    camera_height: float | None = None,
    height_band: tuple[float, float] = (0.05, 2.2),
) -> Offset:
    """Where the robot camera stands relative to a map camera: the robot's matched keypoints
    `pf` lifted to 3-D by its own depth (metres), then PnP (RANSAC) against their map pixels
    `pm`: x_map = R x_robot + t, so the robot camera's centre is t in map camera axes (x right,
    z forward). Rejected with fewer than `min_inliers` inliers, an offset beyond `max_offset`
    metres (a map image that far is not the one the robot is at), a rotation that is not about
    the vertical (pitch + roll beyond `max_tilt_deg`: both cameras are upright), or, given
    `drop` (metres the robot camera stands below the map camera), a height that misses it by
    more than `max_drop_error`: RANSAC on a few wrong matches fits such poses. Given the robot
    camera's `camera_height`, only points within `height_band` metres above the floor are used:
    a floor's or ceiling's repeating texture gives matches that pass the essential-matrix check
    and are wrong by tens of pixels."""
    pm = np.asarray(pm, np.float64).reshape(-1, 2)
    pf = np.asarray(pf, np.float64).reshape(-1, 2)
    h, w = depth.shape[:2]
    u = np.clip(np.round(pf[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.round(pf[:, 1]).astype(int), 0, h - 1)
    z = depth[v, u].astype(np.float64)
    ok = np.isfinite(z) & (z > depth_range[0]) & (z < depth_range[1])
    if camera_height is not None:
        above = camera_height - (pf[:, 1] - intrinsics_robot[3]) * z / intrinsics_robot[1]
        ok &= (above > height_band[0]) & (above < height_band[1])
    if ok.sum() < min_inliers:
        return Offset(False, math.nan, math.nan, 0, f"{int(ok.sum())} matches with depth")
    fx, fy, cx, cy = intrinsics_robot
    pts = np.stack([(pf[ok, 0] - cx) * z[ok] / fx, (pf[ok, 1] - cy) * z[ok] / fy, z[ok]], axis=1)
    found, rvec, tvec, inl = cv2.solvePnPRansac(
        pts,
        pm[ok],
        camera_matrix(intrinsics_map),
        None,
        reprojectionError=3.0,
        iterationsCount=200,
        flags=cv2.SOLVEPNP_EPNP,
    )
    n = 0 if inl is None else len(inl)
    if not found or n < min_inliers:
        return Offset(False, math.nan, math.nan, n, f"{n} PnP inliers")
    t = tvec.ravel()
    r_robot = cv2.Rodrigues(rvec)[0].T  # map camera -> robot camera, as camera_rotation
    tilt = math.degrees(tilt_of(r_robot, yaw_from_rotation(r_robot)))
    if tilt > max_tilt_deg:
        return Offset(False, math.nan, math.nan, n, f"tilt {tilt:.1f} deg")
    if drop is not None and abs(t[1] - drop) > max_drop_error:
        return Offset(False, math.nan, math.nan, n, f"height {t[1]:+.2f} m, not {drop:+.2f}")
    if math.hypot(t[0], t[2]) > max_offset:
        return Offset(False, math.nan, math.nan, n, f"offset {math.hypot(t[0], t[2]):.1f} m")
    return Offset(True, float(t[0]), float(t[2]), n)


def offset_position(image_pose: tuple[float, float, float], offset: Offset) -> tuple[float, float]:
    """World (x, y) of the robot from its map image's pose (yaw counter-clockwise, forward =
    (cos, sin), right = (sin, -cos)) and an accepted offset."""
    x, y, yaw = image_pose
    c, s = math.cos(yaw), math.sin(yaw)
    return x + offset.forward * c + offset.right * s, y + offset.forward * s - offset.right * c
