"""Read a ROS 2 bag in MCAP as PosedFrames, streamed record by record (see vista.robot.bag).

    frames, report = read_bag("run.mcap", BagTopics(), dataset=StreamingDataset())
    for frame in BagReader("run.mcap", topics, downscale=2): ...
"""

from __future__ import annotations

import bisect
import json
import math
import os
import pathlib
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import torch

from vista.data.frame import PosedFrame
from vista.data.undistort import undistort_image
from vista.robot.bag.decode import camera_from_info, decode_color, decode_depth, decode_labels
from vista.robot.bag.tf import FLU_FROM_OPENCV, StampedSamples, TransformTree, transform_matrix
from vista.config import to_config
from vista.robot.bag.topics import (
    COMPRESSED_TYPE, IMAGE_TYPE, INFO_TYPE, LABELS_METADATA, ODOM_TYPE, POSE_TYPE, TF_TYPE, BagError, BagReadError,
    BagReport, BagTopics, log,
)

__all__ = ["BagReader", "read_bag"]


def _stamp(header) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def _frame_id(name: str) -> str:
    return name[1:] if name.startswith("/") else name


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
        self.topics = to_config(BagTopics, topics, "topics")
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
                matrix = transform_matrix(item.transform.translation, item.transform.rotation, f"{topic} message {self.report.messages} transform {index}")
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
            matrix = transform_matrix(pose.position, pose.orientation, f"{topic} message at {stamp:.3f} s")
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
            c2w = c2w @ FLU_FROM_OPENCV
        return c2w, ""


class _MatchState:
    def __init__(self, topics: BagTopics) -> None:
        self.tree = TransformTree()
        self.tf_latest = -math.inf
        self.pending: list[tuple[float, int]] = []
        self.images: dict[int, _Image] = {}
        self.info = StampedSamples()
        self.depth = StampedSamples()
        self.pose = StampedSamples()
        self.labels = StampedSamples()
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
