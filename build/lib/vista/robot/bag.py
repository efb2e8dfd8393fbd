"""ROS 2 bags in MCAP without ROS: read posed RGB-D frames, write the simulator's runs.

    frames, report = read_bag("run.mcap", BagTopics(), dataset=StreamingDataset())
    with BagWriter("sim.mcap", BagTopics(labels="/camera/labels/image_raw")) as bag:
        bag.write_frame(frame, base_pose=[x, y, 0, 0, 0, yaw])

Reading (`BagReader`, `read_bag`) streams the file record by record (mcap's StreamReader, no
summary needed, so a bag whose recorder died still reads up to its last complete chunk) and
decodes with mcap-ros2-support. Topics (`BagTopics`; defaults are a RealSense-style RGB-D camera
plus odometry):
- colour: sensor_msgs/Image (rgb8, bgr8, rgba8, bgra8 (alpha ignored), mono8) or
  sensor_msgs/CompressedImage (jpeg, png);
- depth, registered to the colour image (same size and camera): Image 16UC1 (millimetres) or
  32FC1 (metres; NaN, inf and values <= 0 become 0 = no depth), or a 16-bit png CompressedImage
  (millimetres);
- camera_info: sensor_msgs/CameraInfo; K with plumb_bob / equidistant distortion is undistorted
  on load as the datasets do (vista.data.undistort; the new K keeps size and principal point);
- pose: geometry_msgs/PoseStamped or nav_msgs/Odometry (pose of `child_frame_id`, or
  `pose_frame` for PoseStamped, in header.frame_id), or null to take the camera pose from TF;
- tf / tf_static: tf2_msgs/TFMessage; the camera pose is the chain world -> ... -> camera frame
  (the image's header.frame_id unless `camera_frame` is set), each dynamic link matched by
  nearest stamp. The camera frame is a ROS optical frame (REP 103: x right, y down, z forward,
  i.e. OpenCV, so the chain is the OpenCV c2w); `camera_axes: flu` says it is a body-style
  frame (x forward, y left, z up) instead. The world is z up (REP 103 ENU), as the project's.
- labels (simulator bags only): Image mono8 / mono16 / 16UC1 / 32SC1 label ids; when this topic
  is absent the frames carry no labels (one warning).

Matching: every colour image is one frame; depth, pose and every dynamic TF link are matched by
nearest header stamp within `tolerance` seconds; the camera info is the one nearest in stamp
(calibration does not move). A frame is decided once every stream has passed its stamp by the
tolerance (or at the end of the file), so frames are produced while the file is read.
Images without a match are dropped, counted by reason in `BagReport.dropped` and warned about.

Errors (`BagError` and subclasses): a configured topic missing from the bag, a topic of the
wrong message type, an unknown image encoding or compressed format, streams that never overlap
in time (no frame at all: the error names the topics and their stamp ranges), and a truncated or
corrupt file (`BagReadError`: says how many messages were read; the frames decided before the
damage are in `error.frames` and were already streamed out).

Writing (`BagWriter`) uses the same topics with the standard message definitions of
vista.robot.ros2_msgs, so the files open in `ros2 bag`, Foxglove and this reader: rgb8 colour,
16UC1 (default) or 32FC1 depth, 16UC1 labels, CameraInfo (plumb_bob, zero distortion), Odometry
of base_link in odom with twist by finite differences, /tf (odom -> base_link -> camera_link)
and /tf_static (camera_link -> the optical frame). The label table goes into an MCAP metadata
record named "vista.labels".
"""

from __future__ import annotations

import bisect
import io
import json
import logging
import math
import os
import pathlib
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from vista.data.frame import PosedFrame
from vista.data.undistort import Distortion, undistort_image
from vista import checks
from vista.robot import ros2_msgs

log = logging.getLogger(__name__)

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
_RAW = {  # encoding -> (dtype, channels)
    "rgb8": (np.uint8, 3), "bgr8": (np.uint8, 3), "rgba8": (np.uint8, 4), "bgra8": (np.uint8, 4),
    "mono8": (np.uint8, 1), "mono16": (np.uint16, 1), "16UC1": (np.uint16, 1), "32FC1": (np.float32, 1),
    "32SC1": (np.int32, 1),
}
# OpenCV camera axes expressed in a body-style (x forward, y left, z up) camera frame.
_FLU_FROM_OPENCV = np.array([[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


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

    @classmethod
    def from_dict(cls, values) -> "BagTopics":
        values = checks.config_values(cls, values, "bag topics")
        return cls(**values)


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


# ------------------------------------------------------------------------------------ geometry


def _stamp(header) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def _frame_id(name: str) -> str:
    return name[1:] if name.startswith("/") else name


def _transform(translation, rotation, where: str) -> np.ndarray:
    """4x4 from a translation (x, y, z) and a unit quaternion (x, y, z, w) message."""
    q = np.array([rotation.x, rotation.y, rotation.z, rotation.w], dtype=np.float64)
    t = np.array([translation.x, translation.y, translation.z], dtype=np.float64)
    norm = float(np.linalg.norm(q))
    if not (np.isfinite(q).all() and np.isfinite(t).all()) or abs(norm - 1.0) > 1e-3:
        raise BagError(f"{where}: expected a finite pose with a unit quaternion, got translation {t.tolist()}, "
                       f"quaternion (x, y, z, w) {q.tolist()} (norm {norm:.4g})")
    x, y, z, w = q / norm
    out = np.eye(4)
    out[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                   [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                   [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    out[:3, 3] = t
    return out


def quaternion_xyzw(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix [3, 3] (Shepperd's method)."""
    m = np.asarray(matrix, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    candidates = np.array([trace, m[0, 0], m[1, 1], m[2, 2]])
    k = int(np.argmax(candidates))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


class _Samples:
    """Stamped values of one stream, kept sorted by stamp, with nearest-stamp lookup."""

    def __init__(self) -> None:
        self.stamps: list[float] = []
        self.values: list = []
        self.latest = -math.inf

    def add(self, stamp: float, value) -> None:
        index = bisect.bisect_right(self.stamps, stamp)
        self.stamps.insert(index, stamp)
        self.values.insert(index, value)
        self.latest = max(self.latest, stamp)

    def nearest(self, stamp: float, tolerance: float | None):
        """(value, |stamp difference|) of the nearest sample, or (None, inf); with a tolerance,
        None unless within it."""
        if not self.stamps:
            return None, math.inf
        index = bisect.bisect_left(self.stamps, stamp)
        best, gap = None, math.inf
        for j in (index - 1, index):
            if 0 <= j < len(self.stamps) and abs(self.stamps[j] - stamp) < gap:
                best, gap = self.values[j], abs(self.stamps[j] - stamp)
        if tolerance is not None and gap > tolerance + 1e-9:
            return None, gap
        return best, gap

    def prune(self, before: float) -> None:
        """Forget samples older than `before`, keeping the newest of them (the nearest to later stamps)."""
        cut = bisect.bisect_left(self.stamps, before) - 1
        if cut > 0:
            del self.stamps[:cut], self.values[:cut]


class _TransformTree:
    """TF: static links, dynamic links as stamped samples, one parent per child frame."""

    def __init__(self) -> None:
        self.parent: dict[str, str] = {}
        self.static: dict[str, np.ndarray] = {}
        self.dynamic: dict[str, _Samples] = {}

    def add(self, parent: str, child: str, stamp: float, matrix: np.ndarray, static: bool, where: str) -> None:
        if parent == child:
            raise BagError(f"{where}: a transform from frame {parent!r} to itself")
        known = self.parent.get(child)
        if known is not None and known != parent:
            raise BagError(f"{where}: frame {child!r} has two parents, {known!r} and {parent!r} (TF is a tree)")
        self.parent[child] = parent
        if static:
            self.static[child] = matrix
        else:
            self.dynamic.setdefault(child, _Samples()).add(stamp, matrix)

    def chain(self, frame: str) -> list[str]:
        """`frame` and its ancestors up to the root."""
        out = [frame]
        while out[-1] in self.parent:
            out.append(self.parent[out[-1]])
            if len(out) > 1000:
                raise BagError(f"tf: the frames above {frame!r} form a cycle")
        return out

    def root(self, frame: str) -> str:
        return self.chain(frame)[-1]

    def lookup(self, target: str, source: str, stamp: float, tolerance: float) -> tuple[np.ndarray | None, str]:
        """(T_target_source [4, 4] or None, reason when None)."""
        up_source, up_target = self.chain(source), self.chain(target)
        common = next((frame for frame in up_source if frame in up_target), None)
        if common is None:
            return None, f"no transform chain connects {target!r} and {source!r}"

        def to_ancestor(chain: list[str]) -> tuple[np.ndarray | None, str]:
            out = np.eye(4)
            for child in chain[: chain.index(common)]:
                if child in self.static:
                    link = self.static[child]
                else:
                    link, gap = self.dynamic[child].nearest(stamp, tolerance)
                    if link is None:
                        return None, f"no {self.parent[child]!r} -> {child!r} transform within {tolerance} s (nearest {gap:.3g} s away)"
                out = link @ out
            return out, ""

        common_source, why = to_ancestor(up_source)
        if common_source is None:
            return None, why
        common_target, why = to_ancestor(up_target)
        if common_target is None:
            return None, why
        return np.linalg.inv(common_target) @ common_source, ""


# ------------------------------------------------------------------------------------ images


def _raw_array(msg, topic: str, allowed: tuple[str, ...]) -> np.ndarray:
    """[H, W, C] array of a sensor_msgs/Image in its encoding's dtype (row padding removed)."""
    encoding = msg.encoding
    if encoding not in allowed:
        raise BagError(f"{topic}: unknown image encoding {encoding!r}; expected one of {list(allowed)}")
    base, channels = _RAW[encoding]
    dtype = np.dtype(base).newbyteorder(">" if msg.is_bigendian else "<")
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    row = width * channels * dtype.itemsize
    if height == 0 or width == 0:
        raise BagError(f"{topic}: empty image ({height}x{width})")
    if step < row or len(msg.data) < step * height:
        raise BagError(f"{topic}: {height}x{width} {encoding} image needs step >= {row} and {row * height} bytes, "
                       f"got step {step} and {len(msg.data)} bytes")
    rows = np.frombuffer(msg.data, dtype=np.uint8, count=step * height).reshape(height, step)[:, :row]
    return np.ascontiguousarray(rows).view(dtype).reshape(height, width, channels).astype(dtype.newbyteorder("="))


def _compressed_array(msg, topic: str, depth: bool) -> np.ndarray:
    from PIL import Image

    fmt = msg.format.lower()
    if "compresseddepth" in fmt or not any(codec in fmt for codec in ("jpeg", "jpg", "png")):
        expected = "png (16-bit, millimetres)" if depth else "jpeg or png"
        raise BagError(f"{topic}: unknown compressed image format {msg.format!r}; expected {expected}")
    try:
        image = Image.open(io.BytesIO(bytes(msg.data)))
        image.load()
    except OSError as error:
        raise BagError(f"{topic}: cannot decode the {msg.format!r} image ({error})") from error
    if depth:
        if image.mode not in ("I;16", "I;16B", "I;16L", "I"):
            raise BagError(f"{topic}: expected a 16-bit png depth image (millimetres), got PIL mode {image.mode!r}")
        return np.array(image).astype(np.uint16)[..., None]
    return np.array(image.convert("RGB"))


def decode_color(msg, topic: str, schema: str) -> torch.Tensor:
    """[H, W, 3] float32 in [0, 1] of an Image / CompressedImage colour message."""
    if schema == COMPRESSED_TYPE:
        array = _compressed_array(msg, topic, depth=False)
    else:
        array = _raw_array(msg, topic, COLOR_ENCODINGS)
        if msg.encoding in ("bgr8", "bgra8"):
            array = array[..., [2, 1, 0]]
        elif msg.encoding == "mono8":
            array = np.repeat(array, 3, axis=2)
        array = array[..., :3]
    return torch.from_numpy(np.ascontiguousarray(array)).float() / 255.0


def decode_depth(msg, topic: str, schema: str) -> torch.Tensor:
    """[H, W] float32 metres (0 = no depth) of a 16UC1 (mm), 32FC1 (m) or 16-bit png message."""
    if schema == COMPRESSED_TYPE:
        return torch.from_numpy(_compressed_array(msg, topic, depth=True)[..., 0].astype(np.float32) * 1e-3)
    array = _raw_array(msg, topic, DEPTH_ENCODINGS)[..., 0]
    if msg.encoding == "16UC1":
        metres = array.astype(np.float32) * 1e-3
    else:
        metres = np.where(np.isfinite(array) & (array > 0), array, 0.0).astype(np.float32)
    return torch.from_numpy(metres)


def decode_labels(msg, topic: str) -> torch.Tensor:
    array = _raw_array(msg, topic, LABEL_ENCODINGS)[..., 0]
    return torch.from_numpy(array.astype(np.int32))


@dataclass
class _Camera:
    K: torch.Tensor
    distortion: Distortion
    width: int
    height: int


def camera_from_info(msg, topic: str) -> _Camera:
    """Intrinsics and distortion of a CameraInfo (plumb_bob, equidistant, or all-zero d)."""
    K = torch.tensor(np.asarray(msg.k, dtype=np.float64).reshape(3, 3), dtype=torch.float32)
    if not bool(torch.isfinite(K).all()) or float(K[0, 0]) <= 0 or float(K[1, 1]) <= 0 or float(K[2, 2]) != 1.0:
        raise BagError(f"{topic}: expected intrinsics k with positive focal lengths and k[8] = 1, got {K.tolist()}")
    d = [float(value) for value in msg.d]
    model = (msg.distortion_model or "").lower()
    if not any(d):
        distortion = Distortion()
    elif model == "plumb_bob" and len(d) == 5:
        distortion = Distortion(k1=d[0], k2=d[1], p1=d[2], p2=d[3], k3=d[4])
    elif model == "equidistant" and len(d) == 4:
        distortion = Distortion(k1=d[0], k2=d[1], k3=d[2], k4=d[3], fisheye=True)
    else:
        raise BagError(f"{topic}: unsupported distortion model {msg.distortion_model!r} with {len(d)} coefficients; "
                       "expected plumb_bob (5) or equidistant (4), or all-zero d")
    for name in ("binning_x", "binning_y"):
        if int(getattr(msg, name)) > 1:
            raise BagError(f"{topic}: {name} = {getattr(msg, name)} is not supported (expected 0 or 1)")
    return _Camera(K, distortion, int(msg.width), int(msg.height))


# ------------------------------------------------------------------------------------ reader


@dataclass
class _Image:
    stamp: float
    msg: object
    schema: str
    frame_id: str
    index: int


class BagReader:
    """Iterate the PosedFrames of a bag as the file is read (see the module docstring).

    Args:
        path: the .mcap file.
        topics: `BagTopics` or a mapping of its fields.
        downscale: integer factor applied after undistortion (area filter for colour, nearest
            sample for depth and labels; intrinsics scaled exactly, as vista.data.images does).

    Attributes (after or during iteration): `report` (BagReport), `label_table` (the
    "vista.labels" metadata of bags this project wrote, else None).
    """

    def __init__(self, path: str | os.PathLike, topics: BagTopics | dict | None = None, *, downscale: int = 1):
        self.path = pathlib.Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"bag: {str(self.path)!r} does not exist")
        self.topics = topics if isinstance(topics, BagTopics) else BagTopics.from_dict(topics)
        if isinstance(downscale, bool) or not isinstance(downscale, int) or downscale < 1:
            raise ValueError(f"downscale: expected a positive integer, got {downscale!r}")
        self.downscale = downscale
        self.report = BagReport(path=str(self.path))
        self.label_table: dict | None = None

    # -- streams -------------------------------------------------------------------------------

    def _roles(self) -> dict[str, str]:
        t = self.topics
        roles = {t.image: "image", t.camera_info: "info", t.tf: "tf", t.tf_static: "tf_static"}
        for name, topic in (("depth", t.depth), ("pose", t.pose), ("labels", t.labels)):
            if topic is not None:
                if topic in roles:
                    raise ValueError(f"{name}: topic {topic!r} is already configured as {roles[topic]}")
                roles[topic] = name
        return roles

    _EXPECTED = {
        "image": (IMAGE_TYPE, COMPRESSED_TYPE), "depth": (IMAGE_TYPE, COMPRESSED_TYPE), "labels": (IMAGE_TYPE,),
        "info": (INFO_TYPE,), "pose": (POSE_TYPE, ODOM_TYPE), "tf": (TF_TYPE,), "tf_static": (TF_TYPE,),
    }

    def _check_type(self, topic: str, role: str, schema_name: str) -> None:
        expected = self._EXPECTED[role]
        if schema_name not in expected:
            raise BagError(f"{topic}: expected a {' or '.join(expected)} topic, got {schema_name!r}")

    def _required(self) -> dict[str, str]:
        """topic -> role of the streams a frame cannot do without."""
        t = self.topics
        out = {t.image: "image", t.camera_info: "info"}
        if t.depth is not None:
            out[t.depth] = "depth"
        if t.pose is not None:
            out[t.pose] = "pose"
        return out

    def _check_topics(self, channels: dict[str, str], complete: bool) -> None:
        """Raise for configured topics absent from `channels` (topic -> schema name)."""
        available = ", ".join(f"{topic} ({schema})" for topic, schema in sorted(channels.items())) or "none"
        for topic, role in self._required().items():
            if topic not in channels:
                where = "the bag" if complete else f"the {self.report.messages} messages read"
                raise BagError(f"{topic}: topic not found in {where} ({role} stream); available topics: {available}")
        if self.topics.pose is None and self.topics.tf not in channels and self.topics.tf_static not in channels:
            raise BagError(f"{self.topics.tf}, {self.topics.tf_static}: pose=null takes the camera pose from TF, "
                           f"but the bag has neither topic; available topics: {available}")

    def _summary_channels(self) -> dict[str, str] | None:
        """topic -> schema name from the summary section, or None when the file has none."""
        from mcap.reader import make_reader

        try:
            with open(self.path, "rb") as stream:
                summary = make_reader(stream).get_summary()
        except Exception:  # truncated or corrupt: the streaming pass reports the damage
            return None
        if summary is None:
            return None
        out = {}
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            out[channel.topic] = schema.name if schema is not None else ""
        return out

    # -- iteration -----------------------------------------------------------------------------

    def __iter__(self) -> Iterator[PosedFrame]:
        from mcap.records import Channel, Message, Metadata, Schema
        from mcap.stream_reader import StreamReader
        from mcap_ros2.decoder import DecoderFactory

        roles = self._roles()
        summary = self._summary_channels()
        if summary is not None:
            self._check_topics(summary, complete=True)
            for topic, schema_name in summary.items():
                if topic in roles:
                    self._check_type(topic, roles[topic], schema_name)
            if self.topics.labels is not None and self.topics.labels not in summary:
                log.warning("bag %s: no %s topic: frames carry no labels", self.path, self.topics.labels)
        self._state = _MatchState(self.topics)
        produced: list[PosedFrame] = []
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        decoders: dict[int, object] = {}
        factory = DecoderFactory()
        with open(self.path, "rb") as stream:
            records = StreamReader(stream, validate_crcs=True).records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    break
                except Exception as error:  # anything the MCAP layer raises on damaged bytes
                    for frame in self._finish():  # images whose streams were complete before the damage
                        produced.append(frame)
                        yield frame
                    raise self._damaged(error, produced) from error
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                    role = roles.get(record.topic)
                    if role is not None:
                        schema = schemas.get(record.schema_id)
                        if schema is None:
                            raise BagError(f"{record.topic}: the channel has no message schema (expected a ROS 2 bag)")
                        self._check_type(record.topic, role, schema.name)
                        self._state.schema_names[record.topic] = schema.name
                        decoder = factory.decoder_for(record.message_encoding, schema)
                        if decoder is None:
                            raise BagError(f"{record.topic}: message encoding {record.message_encoding!r} with schema "
                                           f"encoding {schema.encoding!r}; expected cdr messages with ros2msg schemas")
                        decoders[record.id] = decoder
                elif isinstance(record, Metadata) and record.name == LABELS_METADATA:
                    self.label_table = {int(key): value for key, value in json.loads(record.metadata["table"]).items()}
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None or channel.id not in decoders:
                        if channel is not None:
                            self.report.seen(channel.topic, None)
                        continue
                    try:
                        msg = decoders[channel.id](record.data)
                    except Exception as error:
                        for frame in self._finish():
                            produced.append(frame)
                            yield frame
                        raise self._damaged(error, produced, f"cannot decode a {channel.topic} message") from error
                    for frame in self._handle(roles[channel.topic], channel.topic, msg, record.log_time):
                        produced.append(frame)
                        yield frame
        if summary is None:
            self._check_topics({c.topic: (schemas[c.schema_id].name if c.schema_id in schemas else "")
                                for c in channels.values()}, complete=True)
        for frame in self._finish():
            produced.append(frame)
            yield frame
        if self.report.images and not self.report.frames:
            raise BagError(self._no_overlap_message())
        if self.report.dropped:
            log.warning("bag %s: %s", self.path, self.report.summary())

    def _damaged(self, error: Exception, produced: list[PosedFrame], what: str = "truncated or corrupt file") -> BagReadError:
        message = (f"bag {str(self.path)!r}: {what} after {self.report.messages} messages "
                   f"({len(produced)} frames kept): {type(error).__name__}: {error}")
        self.report.error = message
        return BagReadError(message, self.report.messages, produced)

    def _no_overlap_message(self) -> str:
        ranges = self.report.stamp_ranges
        parts = [f"{topic} [{low:.3f}, {high:.3f}] s" for topic, (low, high) in sorted(ranges.items())]
        reasons = ", ".join(f"{n} x {reason}" for reason, n in sorted(self.report.dropped.items()))
        return (f"bag {str(self.path)!r}: none of the {self.report.images} {self.topics.image} images could be matched "
                f"within {self.topics.tolerance} s ({reasons}); the streams do not overlap in time: {'; '.join(parts)}")

    # -- matching ------------------------------------------------------------------------------

    def _handle(self, role: str, topic: str, msg, log_time: int) -> list[PosedFrame]:
        state = self._state
        if role in ("tf", "tf_static"):
            for index, item in enumerate(msg.transforms):
                stamp = _stamp(item.header)
                matrix = _transform(item.transform.translation, item.transform.rotation, f"{topic} message {self.report.messages} transform {index}")
                state.tree.add(_frame_id(item.header.frame_id), _frame_id(item.child_frame_id), stamp, matrix,
                               role == "tf_static", topic)
                if role == "tf":
                    state.tf_latest = max(state.tf_latest, stamp)
            self.report.seen(topic, _stamp(msg.transforms[0].header) if msg.transforms else None)
            return self._ready()
        stamp = _stamp(msg.header)
        self.report.seen(topic, stamp)
        if role == "image":
            self.report.images += 1
            bisect.insort(state.pending, (stamp, self.report.images))
            state.images[self.report.images] = _Image(stamp, msg, self._schema_of(topic), _frame_id(msg.header.frame_id), self.report.images - 1)
        elif role == "info":
            state.info.add(stamp, camera_from_info(msg, topic))
        elif role == "depth":
            state.depth.add(stamp, (msg, self._schema_of(topic), _frame_id(msg.header.frame_id)))
        elif role == "labels":
            state.labels.add(stamp, msg)
        elif role == "pose":
            parent = _frame_id(msg.header.frame_id)
            if hasattr(msg, "child_frame_id"):
                child = _frame_id(msg.child_frame_id) or self.topics.pose_frame
                pose = msg.pose.pose
            else:
                child, pose = self.topics.pose_frame, msg.pose
            matrix = _transform(pose.position, pose.orientation, f"{topic} message at {stamp:.3f} s")
            state.pose.add(stamp, (parent, child, matrix))
        return self._ready()

    def _schema_of(self, topic: str) -> str:
        return self._state.schema_names[topic]

    def _decidable(self, stamp: float) -> bool:
        state, t = self._state, self.topics
        horizon = stamp + t.tolerance
        streams = [state.depth] if t.depth is not None else []
        if t.pose is not None:
            streams.append(state.pose)
        if t.labels is not None and state.labels.stamps:
            streams.append(state.labels)  # labels are optional, but once they stream, wait for them
        if any(stream.latest < horizon for stream in streams):
            return False
        if state.tree.dynamic and state.tf_latest < horizon:
            return False
        return True

    def _ready(self) -> list[PosedFrame]:
        state, out = self._state, []
        while state.pending and (self._decidable(state.pending[0][0]) or len(state.pending) > self.topics.max_pending):
            _, key = state.pending.pop(0)
            frame = self._decide(state.images.pop(key))
            if frame is not None:
                out.append(frame)
        if state.pending:
            oldest = state.pending[0][0] - self.topics.tolerance
            for stream in (state.depth, state.pose, state.labels, *state.tree.dynamic.values()):
                stream.prune(oldest)
        return out

    def _finish(self) -> list[PosedFrame]:
        state, out = getattr(self, "_state", None), []
        if state is None:
            return out
        while state.pending:
            _, key = state.pending.pop(0)
            frame = self._decide(state.images.pop(key))
            if frame is not None:
                out.append(frame)
        return out

    def _decide(self, image: _Image) -> PosedFrame | None:
        state, t, report = self._state, self.topics, self.report
        camera, _ = state.info.nearest(image.stamp, None)
        if camera is None:
            report.drop(f"no {t.camera_info} camera info yet")
            return None
        depth = None
        if t.depth is not None:
            item, gap = state.depth.nearest(image.stamp, t.tolerance)
            if item is None:
                report.drop(f"no {t.depth} depth within {t.tolerance} s")
                return None
            depth_msg, depth_schema, depth_frame = item
            depth = decode_depth(depth_msg, t.depth, depth_schema)
            if depth_frame != image.frame_id and not state.warned_depth_frame:
                state.warned_depth_frame = True
                log.warning("bag %s: depth frame %r differs from the image frame %r; depth must be registered to the "
                            "colour image", self.path, depth_frame, image.frame_id)
        c2w, reason = self._camera_pose(image)
        if c2w is None:
            report.drop(reason)
            return None
        rgb = decode_color(image.msg, t.image, image.schema)
        height, width = rgb.shape[:2]
        if (camera.width, camera.height) not in ((width, height), (0, 0)):
            raise BagError(f"{t.camera_info}: calibration is for {camera.width}x{camera.height}, "
                           f"the {t.image} image is {width}x{height}")
        if depth is not None and tuple(depth.shape) != (height, width):
            raise BagError(f"{t.depth}: depth is {depth.shape[1]}x{depth.shape[0]}, the colour image {width}x{height}; "
                           "depth must be registered to the colour camera")
        labels = None
        if t.labels is not None:
            msg, _ = state.labels.nearest(image.stamp, t.tolerance)
            if msg is None and state.labels.stamps:
                report.unlabelled += 1
            if msg is not None:
                labels = decode_labels(msg, t.labels)
                if tuple(labels.shape) != (height, width):
                    raise BagError(f"{t.labels}: labels are {labels.shape[1]}x{labels.shape[0]}, the image {width}x{height}")
        K = camera.K
        if not camera.distortion.is_zero:
            key = (tuple(K.flatten().tolist()), camera.distortion, width, height)
            if state.grid_key != key:
                from vista.data.undistort import sampling_grid, undistorted_camera

                K_new = undistorted_camera(K, width, height, camera.distortion)
                state.grid = (K_new, sampling_grid(K, K_new, width, height, camera.distortion))
                state.grid_key = key
            rgb, K, depth, labels = undistort_image(rgb, K, camera.distortion, depth, labels, grid=state.grid)
        if self.downscale > 1:
            from vista.data.images import downscale_area, downscale_nearest

            k = self.downscale
            rgb = downscale_area(rgb, k)
            depth = None if depth is None else downscale_nearest(depth, k)
            labels = None if labels is None else downscale_nearest(labels, k)
            K = K.clone()
            K[:2] /= k
        report.frames += 1
        return PosedFrame(rgb=rgb, K=K, c2w=torch.from_numpy(c2w).float(), depth=depth, timestamp=image.stamp,
                          labels=labels, name=f"bag_{image.index:06d}")

    def _camera_pose(self, image: _Image) -> tuple[np.ndarray | None, str]:
        state, t = self._state, self.topics
        camera_frame = t.camera_frame or image.frame_id
        if t.pose is not None:
            item, gap = state.pose.nearest(image.stamp, t.tolerance)
            if item is None:
                return None, f"no {t.pose} pose within {t.tolerance} s"
            parent, child, world_base = item
            if t.world_frame is not None and t.world_frame != parent:
                link, why = state.tree.lookup(t.world_frame, parent, image.stamp, t.tolerance)
                if link is None:
                    return None, f"{t.pose} is in {parent!r}, world_frame is {t.world_frame!r}: {why}"
                world_base = link @ world_base
            if camera_frame == child:
                c2w = world_base
            else:
                base_camera, why = state.tree.lookup(child, camera_frame, image.stamp, t.tolerance)
                if base_camera is None:
                    return None, f"camera frame {camera_frame!r} from {t.pose}'s {child!r}: {why}"
                c2w = world_base @ base_camera
        else:
            world = t.world_frame or state.tree.root(camera_frame)
            if world == camera_frame:
                return None, f"camera frame {camera_frame!r} has no parent in {t.tf} / {t.tf_static}"
            c2w, why = state.tree.lookup(world, camera_frame, image.stamp, t.tolerance)
            if c2w is None:
                return None, f"camera frame {camera_frame!r} in {world!r}: {why}"
        if t.camera_axes == "flu":
            c2w = c2w @ _FLU_FROM_OPENCV
        return c2w, ""


class _MatchState:
    def __init__(self, topics: BagTopics) -> None:
        self.tree = _TransformTree()
        self.tf_latest = -math.inf
        self.pending: list[tuple[float, int]] = []
        self.images: dict[int, _Image] = {}
        self.info = _Samples()
        self.depth = _Samples()
        self.pose = _Samples()
        self.labels = _Samples()
        self.schema_names: dict[str, str] = {}  # topic -> message type, from its channel record
        self.grid_key = None
        self.grid = None
        self.warned_depth_frame = False


def read_bag(path, topics: BagTopics | dict | None = None, *, dataset=None, downscale: int = 1) -> tuple[list[PosedFrame], BagReport]:
    """All frames of a bag (and its report); each frame is also appended to `dataset`
    (a StreamingDataset) as soon as it is decided. Raises BagError / BagReadError (whose
    `frames` hold what was read) as `BagReader` does."""
    reader = BagReader(path, topics, downscale=downscale)
    frames = []
    for frame in reader:
        frames.append(frame)
        if dataset is not None:
            dataset.append(frame)
    return frames, reader.report


# ------------------------------------------------------------------------------------ writer


def _time(stamp: float) -> dict:
    sec = math.floor(stamp)
    nanosec = min(int(round((stamp - sec) * 1e9)), 999_999_999)
    return {"sec": int(sec), "nanosec": nanosec}


def _pose_dict(matrix: np.ndarray) -> dict:
    x, y, z, w = quaternion_xyzw(matrix[:3, :3])
    t = matrix[:3, 3]
    return {"position": {"x": float(t[0]), "y": float(t[1]), "z": float(t[2])},
            "orientation": {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}}


def _transform_dict(parent: str, child: str, stamp: float, matrix: np.ndarray) -> dict:
    pose = _pose_dict(matrix)
    return {"header": {"stamp": _time(stamp), "frame_id": parent}, "child_frame_id": child,
            "transform": {"translation": pose["position"], "rotation": pose["orientation"]}}


def pose6_matrix(pose) -> np.ndarray:
    """4x4 of a robot pose (x, y, z, roll, pitch, yaw), body FLU, R = Rz Ry Rx (vista.geometry)."""
    from vista.geometry import rotation_rpy

    pose = torch.as_tensor(np.asarray(pose, dtype=np.float64).reshape(6))
    out = np.eye(4)
    out[:3, :3] = rotation_rpy(pose[3], pose[4], pose[5]).numpy()
    out[:3, 3] = pose[:3].numpy()
    return out


def base_pose_below(c2w: np.ndarray) -> np.ndarray:
    """(x, y, 0, 0, 0, yaw) under an OpenCV camera: its position on the floor, heading along its
    optical axis projected on the floor (along its left axis turned right when it looks straight down)."""
    forward = c2w[:3, 2]
    if math.hypot(forward[0], forward[1]) > 1e-6:
        yaw = math.atan2(forward[1], forward[0])
    else:
        left = -c2w[:3, 0]
        yaw = math.atan2(left[1], left[0]) - math.pi / 2
    return np.array([c2w[0, 3], c2w[1, 3], 0.0, 0.0, 0.0, yaw])


class BagWriter:
    """Write PosedFrames as a ROS 2 bag in MCAP (see the module docstring).

    Args:
        path: the .mcap file (parent folders are created).
        topics: topic names (`BagTopics`); depth / labels / pose topics set to None are not written.
        depth_encoding: "16UC1" (millimetres, ROS drivers' usual choice) or "32FC1" (metres).
        label_table: the scene's label table (anything vista.data.nerfstudio.normalize_label_table
            accepts), stored as the "vista.labels" metadata record.
        compression: "zstd" (rosbag2's default), "lz4" or "none".
        chunk_size: bytes per MCAP chunk; a crashed writer loses at most the open chunk.
        frames: frame ids (odom, base_link, camera_link, optical frame).
    """

    def __init__(self, path: str | os.PathLike, topics: BagTopics | dict | None = None, *,
                 depth_encoding: str = "16UC1", label_table=None, compression: str = "zstd",
                 chunk_size: int = 1 << 20, frames: tuple[str, str, str, str] = ("odom", "base_link", "camera_link",
                                                                                 "camera_color_optical_frame")):
        from mcap.writer import CompressionType
        from mcap_ros2.writer import Writer

        self.topics = topics if isinstance(topics, BagTopics) else BagTopics.from_dict(topics)
        if depth_encoding not in DEPTH_ENCODINGS:
            raise ValueError(f"depth_encoding: expected one of {list(DEPTH_ENCODINGS)}, got {depth_encoding!r}")
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kinds:
            raise ValueError(f"compression: expected one of {list(kinds)}, got {compression!r}")
        self.depth_encoding = depth_encoding
        self.odom_frame, self.base_frame, self.link_frame, self.optical_frame = frames
        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = Writer(str(self.path), chunk_size=int(chunk_size), compression=kinds[compression])
        self._schemas = {name: self._writer.register_msgdef(name, ros2_msgs.schema_text(name))
                         for name in (IMAGE_TYPE, INFO_TYPE, ODOM_TYPE, TF_TYPE)}
        if label_table is not None:
            from vista.data.nerfstudio import normalize_label_table

            table = normalize_label_table(label_table)
            self._writer.add_metadata(LABELS_METADATA, {"table": json.dumps({str(k): v for k, v in table.items()})})
        self._previous: tuple[float, np.ndarray] | None = None
        self._static_written = False
        self._sequence = 0
        self.frames_written = 0
        self.depth_clipped = 0
        self._closed = False

    def _write(self, topic: str, schema: str, message: dict, stamp: float) -> None:
        nanoseconds = int(round(stamp * 1e9))
        self._writer.write_message(topic, self._schemas[schema], message, log_time=nanoseconds,
                                   publish_time=nanoseconds, sequence=self._sequence)
        self._sequence += 1

    def _image(self, stamp: float, height: int, width: int, encoding: str, array: np.ndarray) -> dict:
        data = np.ascontiguousarray(array).astype(array.dtype.newbyteorder("<"), copy=False).tobytes()
        return {"header": {"stamp": _time(stamp), "frame_id": self.optical_frame}, "height": height, "width": width,
                "encoding": encoding, "is_bigendian": 0, "step": len(data) // height, "data": data}

    def write_frame(self, frame: PosedFrame, base_pose=None) -> None:
        """Write one frame at stamp frame.timestamp (seconds, >= 0).

        base_pose: (x, y, z, roll, pitch, yaw) of base_link in odom; default `base_pose_below`
        the camera. The camera's pose relative to the base goes to /tf at the same stamp.
        """
        if self._closed:
            raise ValueError("write_frame: the bag is closed")
        if not isinstance(frame, PosedFrame):
            raise TypeError(f"frame: expected a PosedFrame, got {type(frame).__name__}")
        stamp = float(frame.timestamp)
        if not (math.isfinite(stamp) and stamp >= 0):
            raise ValueError(f"frame {frame.name!r}: timestamp: expected finite seconds >= 0, got {stamp!r}")
        t = self.topics
        c2w = frame.c2w.double().numpy()
        base = base_pose_below(c2w) if base_pose is None else np.asarray(base_pose, dtype=np.float64).reshape(6)
        if not np.isfinite(base).all():
            raise ValueError(f"base_pose: expected finite (x, y, z, roll, pitch, yaw), got {base.tolist()}")
        odom_base = pose6_matrix(base)
        odom_link = c2w @ np.linalg.inv(_FLU_FROM_OPENCV)
        base_link = np.linalg.inv(odom_base) @ odom_link
        if not self._static_written:
            static = {"transforms": [_transform_dict(self.link_frame, self.optical_frame, stamp, _FLU_FROM_OPENCV)]}
            self._write(t.tf_static, TF_TYPE, static, stamp)
            self._static_written = True
        dynamic = [_transform_dict(self.odom_frame, self.base_frame, stamp, odom_base),
                   _transform_dict(self.base_frame, self.link_frame, stamp, base_link)]
        self._write(t.tf, TF_TYPE, {"transforms": dynamic}, stamp)
        if t.pose is not None:
            self._write(t.pose, ODOM_TYPE, self._odometry(stamp, base, odom_base), stamp)
        K = frame.K.double().numpy()
        projection = np.concatenate([K, np.zeros((3, 1))], axis=1)
        info = {"header": {"stamp": _time(stamp), "frame_id": self.optical_frame}, "height": frame.height,
                "width": frame.width, "distortion_model": "plumb_bob", "d": [0.0] * 5,
                "k": K.reshape(-1).tolist(), "r": np.eye(3).reshape(-1).tolist(), "p": projection.reshape(-1).tolist(),
                "binning_x": 0, "binning_y": 0,
                "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}
        self._write(t.camera_info, INFO_TYPE, info, stamp)
        if t.depth is not None and frame.depth is not None:
            depth = frame.depth.numpy().astype(np.float64)
            if self.depth_encoding == "16UC1":
                millimetres = np.round(depth * 1000.0)
                over = millimetres > 65535
                self.depth_clipped += int(over.sum())
                if over.any():
                    log.warning("bag %s: %d depth values beyond 65.535 m written as 0 (no depth)", self.path, int(over.sum()))
                array = np.where(over, 0, millimetres).astype(np.uint16)
            else:
                array = depth.astype(np.float32)
            self._write(t.depth, IMAGE_TYPE, self._image(stamp, frame.height, frame.width, self.depth_encoding, array), stamp)
        if t.labels is not None and frame.labels is not None:
            ids = frame.labels.numpy()
            if ids.size and (ids.min() < 0 or ids.max() > 65535):
                raise ValueError(f"frame {frame.name!r}: labels: expected ids in [0, 65535] for 16UC1, got [{ids.min()}, {ids.max()}]")
            self._write(t.labels, IMAGE_TYPE, self._image(stamp, frame.height, frame.width, "16UC1", ids.astype(np.uint16)), stamp)
        rgb = np.clip(np.round(frame.rgb.numpy() * 255.0), 0, 255).astype(np.uint8)
        self._write(t.image, IMAGE_TYPE, self._image(stamp, frame.height, frame.width, "rgb8", rgb), stamp)
        self.frames_written += 1

    def _odometry(self, stamp: float, base: np.ndarray, odom_base: np.ndarray) -> dict:
        linear, angular = np.zeros(3), np.zeros(3)
        if self._previous is not None and stamp > self._previous[0]:
            dt = stamp - self._previous[0]
            previous = self._previous[1]
            # Twist in the child frame (nav_msgs/Odometry's convention).
            linear = odom_base[:3, :3].T @ ((odom_base[:3, 3] - previous[:3, 3]) / dt)
            delta = previous[:3, :3].T @ odom_base[:3, :3]
            angle = math.acos(max(-1.0, min(1.0, (np.trace(delta) - 1.0) / 2.0)))
            axis = np.array([delta[2, 1] - delta[1, 2], delta[0, 2] - delta[2, 0], delta[1, 0] - delta[0, 1]])
            norm = np.linalg.norm(axis)
            angular = axis / norm * angle / dt if norm > 1e-12 else np.zeros(3)
        self._previous = (stamp, odom_base)
        vector = lambda v: {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}  # noqa: E731
        return {"header": {"stamp": _time(stamp), "frame_id": self.odom_frame}, "child_frame_id": self.base_frame,
                "pose": {"pose": _pose_dict(odom_base), "covariance": [0.0] * 36},
                "twist": {"twist": {"linear": vector(linear), "angular": vector(angular)}, "covariance": [0.0] * 36}}

    def close(self) -> None:
        """Write the summary section and close the file (safe to call twice)."""
        if not self._closed:
            self._closed = True
            self._writer.finish()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_bag(path, frames: list[PosedFrame], topics: BagTopics | dict | None = None, *, base_poses=None, **options) -> pathlib.Path:
    """Write `frames` (with optional base_poses [N, 6]) to a bag; options go to BagWriter."""
    with BagWriter(path, topics, **options) as writer:
        for index, frame in enumerate(frames):
            writer.write_frame(frame, None if base_poses is None else base_poses[index])
    return pathlib.Path(path)
