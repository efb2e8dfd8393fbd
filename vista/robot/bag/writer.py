"""Write PosedFrames as a ROS 2 bag in MCAP (see vista.robot.bag).

    with BagWriter("sim.mcap", BagTopics(labels="/camera/labels/image_raw"), label_table=scene.labels) as bag:
        bag.write_frame(frame, base_pose=[x, y, 0, 0, 0, yaw])
    write_bag("sim.mcap", frames, topics, base_poses=poses)
"""

from __future__ import annotations

import json
import math
import os
import pathlib

import numpy as np
import torch

from vista.data.frame import PosedFrame
from vista.robot import ros2_msgs
from vista.robot.bag.tf import FLU_FROM_OPENCV, quaternion_xyzw
from vista.config import to_config
from vista.robot.bag.topics import DEPTH_ENCODINGS, IMAGE_TYPE, INFO_TYPE, LABELS_METADATA, ODOM_TYPE, TF_TYPE, BagTopics, log

__all__ = ["BagWriter", "base_pose_below", "pose6_matrix", "write_bag"]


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

        self.topics = to_config(BagTopics, topics, "topics")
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
        odom_link = c2w @ np.linalg.inv(FLU_FROM_OPENCV)
        base_link = np.linalg.inv(odom_base) @ odom_link
        if not self._static_written:
            static = {"transforms": [_transform_dict(self.link_frame, self.optical_frame, stamp, FLU_FROM_OPENCV)]}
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
