"""Perception service settings (env prefix IR_PERCEPTION_)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from shared.conventions import STRUCTURE_IDS
from shared.service import ServiceConfig

WEIGHTS_DIR = Path(__file__).resolve().parents[2] / "weights"


TRACK = "odometry"  # estimated VLAD-PR's position between PnP fixes (PerceptionConfig.track)
TRACKS = ("off", "odometry", "calibrated")
# estimated VLAD-PR tracked: unmatched masks take the map objects projected into them
# (PerceptionConfig.reproject)
REPROJECT = True
# estimated VLAD-PR tracked: a fix that jumps is taken once others confirm it
# (PerceptionConfig.gate)
GATE = True


class PerceptionConfig(ServiceConfig):
    model_config = SettingsConfigDict(env_prefix="IR_PERCEPTION_", extra="ignore")

    # gt: the simulator's instance ids and pose in each frame; estimated: RGB + depth only
    # (segmentation network, RootSIFT association, place recognition, essential-matrix yaw)
    mode: Literal["gt", "estimated"] = "gt"
    map_path: str | None = None  # also set / changed live by a Goal message with map_path
    # GT localisation to a map image: "position" (the default) = nearest by 2-D position only
    # (ObjectReact's GT localiser, the paper's GT-PR, every version-2 table); "pose" = position
    # + heading_weight * |yaw difference| (the first benchmark's, on version-1 scenes);
    # "shared" = the image sharing the most visible instances (ties: nearest by pose).
    localize: Literal["position", "pose", "shared"] = "position"
    heading_weight: float = Field(0.5, ge=0)  # metres per radian, for "pose" and "shared"
    match_window: int = Field(10, ge=0)  # map images either side of the localised one
    structure_ids: list[int] = list(STRUCTURE_IDS)  # never objects: culled like the map does
    # estimated mode: "vlad" = VLAD-PR over the map images; "gt" = GT-PR, the nearest map image
    # to the simulator's true position read from sim/truth (an evaluation setting)
    place: Literal["vlad", "gt"] = "vlad"
    segmenter: Path = WEIGHTS_DIR / "seg" / "segmenter.onnx"
    vocabulary: Path = WEIGHTS_DIR / "vlad" / "vocabulary.npz"
    associate_window: int = Field(1, ge=0)  # map images either side matched feature by feature
    # verified matches inside both masks to associate a frame mask with a map node: on
    # validation scenes 900-903 (bench/perception_frames.py) 2 matched 4.05 masks per frame
    # at precision 0.83, 3 matched 3.33 at 0.80
    min_score: int = Field(2, ge=1)
    # estimated mode: until the first accepted yaw of an episode (at most this long) the objects
    # say heading_known=False, and a controller that steers by the intent turns on the spot to
    # find a view it can measure the yaw from; 0: never (the intent then starts from the
    # localised image's yaw, 130-180 deg off at a Reverse start)
    heading_search_s: float = Field(0.0, ge=0)
    # estimated mode: the robot's position is its localised map image's ("image", the paper's)
    # or that image's moved by the robot's offset from it ("pnp": PnP of the matches with the
    # frame's depth, where it has >= 20 inliers, an upright camera at the right height, within
    # 3 m). On validation scenes 900-911 the closed loop did not change: off by default
    position: Literal["image", "pnp"] = "image"
    # estimated mode, VLAD-PR: "odometry" carries the position by the commands from one PnP
    # fix to the next (the robot's offset from its localised image, as position="pnp"), and
    # where VLAD-PR's pick has fewer verified matches than a yaw needs (15; most frames turned
    # away from the teach run's views) localises to the map image nearest it. On validation
    # scenes 900-911 (IntentReact, 48 episodes): SR 50.0 -> 60.4, paired +10.4 [+0.0, +20.8],
    # SPL +8.1 [+0.8, +16.3]. "off": the localised image's position, the search's pick. GT-PR
    # (an evaluation setting) keeps the paper's: the image nearest the true position, its pose.
    # "calibrated": as "odometry", the commanded turns corrected by a gain and a curvature
    # fitted to the stretches between yaw fixes (services/perception/estimated/odometry.py)
    track: Literal["off", "odometry", "calibrated"] = TRACK
    # estimated mode, VLAD-PR tracked: a frame mask no feature matched takes the map object
    # whose node points, projected from the tracked pose (after the episode's first PnP fix),
    # land in it where the frame's depth agrees (a robot turned back along the teach run
    # matches next to nothing by its features). On validation scenes 900-935 (IntentReact, 144
    # episodes): SR 50.7 -> 70.1, paired +19.4 [+11.1, +27.8], Reverse 0 -> 17 of 36
    reproject: bool = REPROJECT
    # estimated mode, VLAD-PR tracked: after the episode's first PnP fix, a position fix more
    # than 0.5 m or a yaw more than 15 deg from the carried one is held until 3 within 10
    # frames agree (services/perception/estimated/fixgate.py): a frame matched to a look-alike
    # object moved the tracked position by metres, and every reprojected frame after it. On
    # validation scenes (IntentReact): 900-935 within noise (SR +0.7 [-4.9, +6.2]); 900-911 on
    # a base 5 % off its commands SR +10.4 [+0.0, +20.8], level with the exact base
    gate: bool = GATE
    # estimated mode: the motion between frames that carries the yaw and position is the
    # base's own measure (base/odom, shared/odometry.py) wherever it comes with the frames,
    # the commands heard on safety/cmd elsewhere; false: always the commands
    base_odometry: bool = True
