"""Bag topics and message types, the read report, and the errors (see vista.robot.bag).

    topics = BagTopics(labels="/camera/labels/image_raw", tolerance=0.02)  # or to_config(BagTopics, cfg.topics)
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass, field

from vista.data.frame import PosedFrame

__all__ = ["BagError", "BagReadError", "BagReport", "BagTopics"]

log = logging.getLogger("vista.robot.bag")

LABELS_METADATA = "vista.labels"
IMAGE_TYPE = "sensor_msgs/msg/Image"
COMPRESSED_TYPE = "sensor_msgs/msg/CompressedImage"
INFO_TYPE = "sensor_msgs/msg/CameraInfo"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
ODOM_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"

COLOR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8")
DEPTH_ENCODINGS = ("16UC1", "32FC1")
LABEL_ENCODINGS = ("mono8", "mono16", "16UC1", "32SC1")


class BagError(ValueError):
    """A bag that cannot be read as configured (names the topic and what was expected)."""


class BagReadError(BagError):
    """A truncated or corrupt file. `messages_read`: messages decoded before the damage;
    `frames`: the frames produced from them (already streamed to the consumer)."""

    def __init__(self, message: str, messages_read: int, frames: list[PosedFrame] | None = None):
        super().__init__(message)
        self.messages_read = messages_read
        self.frames = frames if frames is not None else []


@dataclass
class BagTopics:
    """Topics, frames and matching of a bag (see the module docstring).

    Attributes:
        image: colour topic (Image or CompressedImage).
        depth: depth topic registered to the colour image, or None (RGB-only frames).
        camera_info: CameraInfo of the colour camera.
        pose: PoseStamped / Odometry topic, or None to take the camera pose from TF alone.
        tf, tf_static: TFMessage topics (either may be absent from the bag).
        labels: label-id image topic (simulator bags), or None.
        world_frame: frame the poses are expressed in; None: the pose messages' header frame,
            else the root of the TF tree that holds the camera frame.
        pose_frame: the frame a PoseStamped describes (Odometry names its child_frame_id).
        camera_frame: frame of the colour camera; None: the image's header.frame_id.
        camera_axes: "opencv" (a ROS optical frame) or "flu" (x forward, y left, z up).
        tolerance: seconds within which stamps of different streams match.
        max_pending: images waiting for slower streams before the oldest is decided anyway.
    """

    image: str = "/camera/color/image_raw"
    depth: str | None = "/camera/aligned_depth_to_color/image_raw"
    camera_info: str = "/camera/color/camera_info"
    pose: str | None = "/odom"
    tf: str = "/tf"
    tf_static: str = "/tf_static"
    labels: str | None = None
    world_frame: str | None = None
    pose_frame: str = "base_link"
    camera_frame: str | None = None
    camera_axes: str = "opencv"
    tolerance: float = 0.02
    max_pending: int = 64

    def __post_init__(self) -> None:
        if self.camera_axes not in ("opencv", "flu"):
            raise ValueError(f"camera_axes: expected 'opencv' or 'flu', got {self.camera_axes!r}")
        if not (isinstance(self.tolerance, (int, float)) and self.tolerance >= 0 and math.isfinite(self.tolerance)):
            raise ValueError(f"tolerance: expected a non-negative number of seconds, got {self.tolerance!r}")
        if int(self.max_pending) < 1:
            raise ValueError(f"max_pending: expected a positive number of images, got {self.max_pending!r}")
        for name in ("image", "camera_info"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ValueError(f"{name}: expected a topic name, got {getattr(self, name)!r}")


@dataclass
class BagReport:
    """What a read did: messages decoded per topic, images seen, frames produced, images dropped
    by reason, and the stamp range (seconds) of every stream."""

    path: str = ""
    messages: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    images: int = 0
    frames: int = 0
    dropped: dict[str, int] = field(default_factory=dict)
    unlabelled: int = 0  # frames kept without labels although the labels topic streams
    stamp_ranges: dict[str, list[float]] = field(default_factory=dict)
    error: str | None = None

    def drop(self, reason: str) -> None:
        if reason not in self.dropped:
            log.warning("bag %s: dropping an image: %s (further drops are counted in the report)", self.path, reason)
        self.dropped[reason] = self.dropped.get(reason, 0) + 1

    def seen(self, topic: str, stamp: float | None) -> None:
        self.messages += 1
        self.per_topic[topic] = self.per_topic.get(topic, 0) + 1
        if stamp is not None:
            low_high = self.stamp_ranges.setdefault(topic, [stamp, stamp])
            low_high[0], low_high[1] = min(low_high[0], stamp), max(low_high[1], stamp)

    def summary(self) -> str:
        dropped = sum(self.dropped.values())
        text = f"{self.frames} frames from {self.images} images ({self.messages} messages)"
        if dropped:
            text += "; dropped " + ", ".join(f"{n} ({reason})" for reason, n in sorted(self.dropped.items()))
        if self.unlabelled:
            text += f"; {self.unlabelled} frames without labels within the tolerance"
        return text

    def to_dict(self) -> dict:
        return asdict(self)
