"""ROS 2 bags in MCAP: message definitions, writer -> reader round trip of a simulated capture,
every image encoding, undistortion, nearest-stamp matching, and every bad-input case."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
import torch
from PIL import Image

from vista.config import to_config
from vista.data import StreamingDataset
from vista.data.nerfstudio import normalize_label_table
from vista.data.undistort import Distortion, undistort_image
from vista.robot import ros2_msgs
from vista.robot.bag import (BagError, BagReadError, BagReader, BagTopics, BagWriter, pose6_matrix, quaternion_xyzw,
                             read_bag, write_bag)
from vista.robot.bag.tf import FLU_FROM_OPENCV

SIM_TOPICS = BagTopics(labels="/camera/labels/image_raw")


@pytest.fixture(scope="module")
def capture():
    from vista.sim import capture_frames, make_scene

    scene = make_scene("default", seed=0)
    frames = capture_frames(scene, num_frames=6, width=32, height=24, seed=0, device="cpu")
    return scene, frames


@pytest.fixture(scope="module")
def sim_bag(capture, tmp_path_factory):
    scene, frames = capture
    path = tmp_path_factory.mktemp("bag") / "sim.mcap"
    write_bag(path, frames, SIM_TOPICS, label_table=scene.labels)
    return path


# ---------------------------------------------------------------------------- hand-made bags


def _stamp(t):
    sec = math.floor(t)
    return {"sec": sec, "nanosec": int(round((t - sec) * 1e9))}


def _image(t, array, encoding, frame="cam", bigendian=False):
    array = np.ascontiguousarray(array)
    if bigendian:
        array = array.astype(array.dtype.newbyteorder(">"))
    height, width = array.shape[:2]
    data = array.tobytes()
    return {"header": {"stamp": _stamp(t), "frame_id": frame}, "height": height, "width": width, "encoding": encoding,
            "is_bigendian": int(bigendian), "step": len(data) // height, "data": data}


def _compressed(t, array, fmt, frame="cam"):
    buffer = io.BytesIO()
    Image.fromarray(array).save(buffer, **({"format": "JPEG", "quality": 95, "subsampling": 0} if "jpeg" in fmt else {"format": "PNG"}))
    return {"header": {"stamp": _stamp(t), "frame_id": frame}, "format": fmt, "data": buffer.getvalue()}


def _info(t, K, width, height, d=(0.0,) * 5, model="plumb_bob"):
    return {"header": {"stamp": _stamp(t), "frame_id": "cam"}, "height": height, "width": width, "distortion_model": model,
            "d": list(d), "k": np.asarray(K, dtype=np.float64).reshape(-1).tolist(), "r": np.eye(3).reshape(-1).tolist(),
            "p": np.concatenate([np.asarray(K), np.zeros((3, 1))], 1).reshape(-1).tolist()}


def _pose(t, matrix, frame="map"):
    x, y, z, w = quaternion_xyzw(matrix[:3, :3])
    p = matrix[:3, 3]
    return {"header": {"stamp": _stamp(t), "frame_id": frame},
            "pose": {"position": {"x": p[0], "y": p[1], "z": p[2]}, "orientation": {"x": x, "y": y, "z": z, "w": w}}}


def _tf(t, parent, child, matrix):
    x, y, z, w = quaternion_xyzw(matrix[:3, :3])
    p = matrix[:3, 3]
    return {"transforms": [{"header": {"stamp": _stamp(t), "frame_id": parent}, "child_frame_id": child,
                            "transform": {"translation": {"x": p[0], "y": p[1], "z": p[2]},
                                          "rotation": {"x": x, "y": y, "z": z, "w": w}}}]}


def _write(path, records, chunk_size=1 << 20):
    """records: (topic, type, stamp, message dict), written in order."""
    from mcap_ros2.writer import Writer

    with open(path, "wb") as stream:
        writer = Writer(stream, chunk_size=chunk_size)
        schemas = {}
        for topic, kind, stamp, message in records:
            if kind not in schemas:
                schemas[kind] = writer.register_msgdef(kind, ros2_msgs.schema_text(kind))
            writer.write_message(topic, schemas[kind], message, log_time=int(stamp * 1e9))
        writer.finish()
    return path


K = np.array([[20.0, 0.0, 8.0], [0.0, 20.0, 6.0], [0.0, 0.0, 1.0]])
IMAGE, INFO, POSE = "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "geometry_msgs/msg/PoseStamped"
POSED = BagTopics(image="/rgb", depth=None, camera_info="/info", pose="/pose", pose_frame="cam", tolerance=0.01)


def _pose_at(t):
    return pose6_matrix([t, 0.5 * t, 1.0, 0.1, -0.2, 0.3 * t])


def _simple_bag(path, colour_messages, pose_times=None, extra=()):
    records = [("/info", INFO, 0.0, _info(0.0, K, 16, 12))]
    for t in pose_times if pose_times is not None else [m["header"]["stamp"]["sec"] + m["header"]["stamp"]["nanosec"] * 1e-9 for _, m in colour_messages]:
        records.append(("/pose", POSE, t, _pose(t, _pose_at(t))))
    for kind, message in colour_messages:
        stamp = message["header"]["stamp"]
        records.append(("/rgb", kind, stamp["sec"] + stamp["nanosec"] * 1e-9, message))
    records.extend(extra)
    return _write(path, records)


# ---------------------------------------------------------------------------- definitions


def test_message_definitions_are_concatenated_ros2_msg_text():
    from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

    text = ros2_msgs.schema_text("sensor_msgs/msg/CameraInfo")
    sections = text.split(ros2_msgs.SEPARATOR + "\n")
    assert [s.splitlines()[0] for s in sections[1:]] == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time",
                                                         "MSG: sensor_msgs/RegionOfInterest"]
    fields = [line.split()[1] for line in sections[0].splitlines() if line and not line.startswith("#")]
    assert fields == ["header", "height", "width", "distortion_model", "d", "k", "r", "p", "binning_x", "binning_y", "roi"]
    for name in ros2_msgs.MESSAGE_TYPES:
        schema = ros2_msgs.schema_text(name)
        encode, decode = serialize_dynamic(name, schema)[name], generate_dynamic(name, schema)[name]
        assert decode(encode({})) is not None
    odom = {"header": {"stamp": {"sec": 7, "nanosec": 9}, "frame_id": "odom"}, "child_frame_id": "base_link",
            "pose": {"pose": {"position": {"x": 1.5}, "orientation": {"w": 1.0}}, "covariance": [0.5] * 36}}
    name = "nav_msgs/msg/Odometry"
    out = generate_dynamic(name, ros2_msgs.schema_text(name))[name](serialize_dynamic(name, ros2_msgs.schema_text(name))[name](odom))
    assert (out.header.stamp.sec, out.header.stamp.nanosec, out.child_frame_id) == (7, 9, "base_link")
    assert out.pose.pose.position.x == 1.5 and list(out.pose.covariance) == [0.5] * 36
    with pytest.raises(ValueError, match="no definition"):
        ros2_msgs.schema_text("sensor_msgs/msg/PointCloud2")


def test_written_bag_has_the_ros2_profile_and_decodes_with_the_standard_reader(sim_bag):
    """What ros2 bag / Foxglove see: profile ros2, ros2msg schemas, cdr channels, decodable."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(sim_bag, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert all(c.message_encoding == "cdr" for c in summary.channels.values())
        assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
        decoded = [m for m in reader.iter_decoded_messages(topics=["/camera/color/image_raw"])]
    assert types == {"/tf_static": "tf2_msgs/msg/TFMessage", "/tf": "tf2_msgs/msg/TFMessage", "/odom": "nav_msgs/msg/Odometry",
                     "/camera/color/camera_info": "sensor_msgs/msg/CameraInfo",
                     "/camera/aligned_depth_to_color/image_raw": "sensor_msgs/msg/Image",
                     "/camera/labels/image_raw": "sensor_msgs/msg/Image", "/camera/color/image_raw": "sensor_msgs/msg/Image"}
    assert len(decoded) == 6 and decoded[0].decoded_message.encoding == "rgb8"


# ---------------------------------------------------------------------------- round trip


def test_simulated_capture_round_trip_by_odometry_and_by_tf(capture, sim_bag):
    scene, frames = capture
    dataset = StreamingDataset()
    by_odom, report = read_bag(sim_bag, SIM_TOPICS, dataset=dataset)
    by_tf, _ = read_bag(sim_bag, BagTopics(pose=None, labels="/camera/labels/image_raw"))
    assert len(dataset) == len(by_odom) == len(by_tf) == len(frames) and report.frames == 6 and not report.dropped
    for original, odom, tf in zip(frames, by_odom, by_tf):
        torch.testing.assert_close(odom.c2w, original.c2w, atol=1e-5, rtol=0)
        torch.testing.assert_close(tf.c2w, original.c2w, atol=1e-5, rtol=0)
        torch.testing.assert_close(odom.K, original.K)
        assert float((odom.rgb - original.rgb).abs().max()) <= 0.5 / 255 + 1e-6  # 8-bit quantisation
        assert float((odom.depth - original.depth).abs().max()) <= 0.5e-3 + 1e-6  # millimetres
        assert torch.equal(odom.labels, original.labels)
        assert abs(odom.timestamp - original.timestamp) < 1e-9
    reader = BagReader(sim_bag, SIM_TOPICS)
    list(reader)
    assert reader.label_table == normalize_label_table(scene.labels)
    # 32FC1 depth keeps metres exactly (float32).
    path = sim_bag.parent / "float_depth.mcap"
    write_bag(path, frames[:2], BagTopics(), depth_encoding="32FC1")
    floats, _ = read_bag(path)
    torch.testing.assert_close(floats[1].depth, frames[1].depth)


def test_every_colour_and_depth_encoding(tmp_path):
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (12, 16, 3), dtype=np.uint8)
    alpha = np.full((12, 16, 1), 200, np.uint8)
    gray = rng.integers(0, 256, (12, 16), dtype=np.uint8)
    rows, cols = np.meshgrid(np.linspace(0, 1, 12), np.linspace(0, 1, 16), indexing="ij")
    smooth = (np.stack([rows, cols, 1 - rows], -1) * 200 + 20).astype(np.uint8)
    cases = [
        (IMAGE, _image(0.1, rgb, "rgb8"), rgb),
        (IMAGE, _image(0.2, rgb[..., ::-1], "bgr8"), rgb),
        (IMAGE, _image(0.3, np.concatenate([rgb, alpha], 2), "rgba8"), rgb),
        (IMAGE, _image(0.4, np.concatenate([rgb[..., ::-1], alpha], 2), "bgra8"), rgb),
        (IMAGE, _image(0.5, gray, "mono8"), np.repeat(gray[..., None], 3, 2)),
        ("sensor_msgs/msg/CompressedImage", _compressed(0.6, rgb, "png"), rgb),
        ("sensor_msgs/msg/CompressedImage", _compressed(0.7, smooth, "rgb8; jpeg compressed bgr8"), smooth),
    ]
    raw = _simple_bag(tmp_path / "raw.mcap", [(kind, message) for kind, message, _ in cases if kind == IMAGE])
    packed = _simple_bag(tmp_path / "packed.mcap", [(kind, message) for kind, message, _ in cases if kind != IMAGE])
    frames = read_bag(raw, POSED)[0] + read_bag(packed, POSED)[0]
    assert len(frames) == len(cases)
    for frame, (kind, message, expected) in zip(frames, cases):
        got = (frame.rgb.numpy() * 255).round()
        limit = 8 if "jpeg" in message.get("format", "") else 0
        assert np.abs(got - expected).max() <= limit, message.get("encoding", message.get("format"))
        np.testing.assert_allclose(frame.c2w.numpy(), _pose_at(frame.timestamp), atol=1e-6)
    # Depth: 16UC1 millimetres (also big-endian), 32FC1 metres with NaN / inf / negative -> 0, 16-bit png.
    mm = rng.integers(0, 5000, (12, 16)).astype(np.uint16)
    metres = rng.uniform(0.2, 4.0, (12, 16)).astype(np.float32)
    metres[0, :3] = [np.nan, np.inf, -1.0]
    depth_records = [("/depth", IMAGE, 0.1, _image(0.1, mm, "16UC1")), ("/depth", IMAGE, 0.2, _image(0.2, mm, "16UC1", bigendian=True)),
                     ("/depth", IMAGE, 0.3, _image(0.3, metres, "32FC1"))]
    depth_topics = BagTopics(**{**POSED.__dict__, "depth": "/depth"})
    path = _simple_bag(tmp_path / "depth.mcap", [(IMAGE, _image(t, rgb, "rgb8")) for t in (0.1, 0.2, 0.3)],
                       extra=depth_records)
    frames, _ = read_bag(path, depth_topics)
    png = _simple_bag(tmp_path / "png_depth.mcap", [(IMAGE, _image(0.4, rgb, "rgb8"))],
                      extra=[("/depth", "sensor_msgs/msg/CompressedImage", 0.4, _compressed(0.4, mm, "16UC1; png"))])
    frames += read_bag(png, depth_topics)[0]
    for frame in (frames[0], frames[1], frames[3]):
        np.testing.assert_allclose(frame.depth.numpy(), mm * 1e-3, rtol=1e-6)
    expected = np.where(np.isfinite(metres) & (metres > 0), metres, 0)
    np.testing.assert_array_equal(frames[2].depth.numpy(), expected)


def test_unknown_encoding_and_format_name_the_topic(tmp_path):
    yuv = _image(0.1, np.zeros((12, 16, 2), np.uint8), "yuv422")
    with pytest.raises(BagError, match=r"/rgb: unknown image encoding 'yuv422'"):
        read_bag(_simple_bag(tmp_path / "a.mcap", [(IMAGE, yuv)]), POSED)
    tiff = {"header": {"stamp": _stamp(0.1), "frame_id": "cam"}, "format": "tiff", "data": b"II*\x00"}
    with pytest.raises(BagError, match=r"/rgb: unknown compressed image format 'tiff'"):
        read_bag(_simple_bag(tmp_path / "b.mcap", [("sensor_msgs/msg/CompressedImage", tiff)]), POSED)


def test_camera_info_distortion_is_undistorted_on_load(tmp_path):
    rng = np.random.default_rng(2)
    rgb = rng.integers(0, 256, (12, 16, 3), dtype=np.uint8)
    d = (-0.2, 0.05, 0.001, -0.002, 0.0)
    records = [("/info", INFO, 0.0, _info(0.0, K, 16, 12, d)), ("/pose", POSE, 0.1, _pose(0.1, _pose_at(0.1))),
               ("/rgb", IMAGE, 0.1, _image(0.1, rgb, "rgb8"))]
    frames, _ = read_bag(_write(tmp_path / "d.mcap", records), POSED)
    distortion = Distortion(k1=d[0], k2=d[1], p1=d[2], p2=d[3], k3=d[4])
    rgb_ref, K_ref, _, _ = undistort_image(torch.from_numpy(rgb).float() / 255, torch.tensor(K, dtype=torch.float32), distortion)
    torch.testing.assert_close(frames[0].K, K_ref)
    torch.testing.assert_close(frames[0].rgb, rgb_ref)
    assert float(frames[0].K[0, 0]) < 20.0  # barrel distortion: the undistorted camera is wider
    bad = [("/info", INFO, 0.0, _info(0.0, K, 16, 12, (0.1,) * 8, "rational_polynomial"))] + records[1:]
    with pytest.raises(BagError, match="/info: unsupported distortion model 'rational_polynomial'"):
        read_bag(_write(tmp_path / "e.mcap", bad), POSED)


def test_nearest_stamp_matching_counts_drops(tmp_path):
    """Images at 30 Hz, poses at 10 Hz (tolerance 10 ms): frames are the images with a pose
    within the tolerance, each posed by the nearest pose (brute force below); the rest dropped."""
    rgb = np.zeros((12, 16, 3), np.uint8)
    image_times = np.round(np.arange(30) / 30.0 + 0.001, 6)
    pose_times = np.round(np.arange(10) / 10.0 + 0.004, 6)
    path = _simple_bag(tmp_path / "m.mcap", [(IMAGE, _image(t, rgb, "rgb8")) for t in image_times], pose_times=pose_times)
    frames, report = read_bag(path, POSED)
    gaps = np.abs(image_times[:, None] - pose_times[None]).min(1)
    kept = image_times[gaps <= 0.01]
    assert [f.timestamp for f in frames] == pytest.approx(kept.tolist())
    assert report.dropped == {"no /pose pose within 0.01 s": int((gaps > 0.01).sum())} and report.images == 30
    for frame in frames:
        nearest = pose_times[np.abs(pose_times - frame.timestamp).argmin()]
        np.testing.assert_allclose(frame.c2w.numpy(), _pose_at(nearest), atol=1e-6)


def test_tf_chain_world_base_camera(tmp_path):
    """PoseStamped of base_link in map plus a static base_link -> camera_link -> optical chain."""
    rgb = np.zeros((12, 16, 3), np.uint8)
    mount = pose6_matrix([0.2, 0.0, 0.5, 0.0, 0.3, 0.0])
    records = [("/info", INFO, 0.0, _info(0.0, K, 16, 12)),
               ("/tf_static", "tf2_msgs/msg/TFMessage", 0.0, _tf(0.0, "base_link", "camera_link", mount)),
               ("/tf_static", "tf2_msgs/msg/TFMessage", 0.0, _tf(0.0, "camera_link", "optical", FLU_FROM_OPENCV))]
    for t in (0.1, 0.2):
        records += [("/pose", POSE, t, _pose(t, _pose_at(t))), ("/rgb", IMAGE, t, _image(t, rgb, "rgb8", frame="optical"))]
    topics = BagTopics(image="/rgb", depth=None, camera_info="/info", pose="/pose", pose_frame="base_link")
    frames, _ = read_bag(_write(tmp_path / "tf.mcap", records), topics)
    for frame in frames:
        np.testing.assert_allclose(frame.c2w.numpy(), _pose_at(frame.timestamp) @ mount @ FLU_FROM_OPENCV, atol=1e-6)
    # camera_axes="flu": the image frame is camera_link itself (x forward, y left, z up).
    flu = BagTopics(image="/rgb", depth=None, camera_info="/info", pose="/pose", camera_frame="camera_link", camera_axes="flu")
    frames, _ = read_bag(tmp_path / "tf.mcap", flu)
    np.testing.assert_allclose(frames[0].c2w.numpy(), _pose_at(0.1) @ mount @ FLU_FROM_OPENCV, atol=1e-6)
    unknown = BagTopics(image="/rgb", depth=None, camera_info="/info", pose="/pose", camera_frame="nowhere")
    with pytest.raises(BagError, match="no transform chain"):
        read_bag(tmp_path / "tf.mcap", unknown)


# ---------------------------------------------------------------------------- bad input


def test_missing_topic_and_wrong_type_name_the_topic(sim_bag):
    with pytest.raises(BagError, match=r"/stereo/depth: topic not found in the bag \(depth stream\); available topics: "
                                       r".*/camera/color/image_raw \(sensor_msgs/msg/Image\)"):
        read_bag(sim_bag, BagTopics(depth="/stereo/depth"))
    with pytest.raises(BagError, match="/camera/labels/image_raw: expected a geometry_msgs/msg/PoseStamped or "
                                       "nav_msgs/msg/Odometry topic, got 'sensor_msgs/msg/Image'"):
        read_bag(sim_bag, BagTopics(pose="/camera/labels/image_raw"))
    with pytest.raises(ValueError, match="pose: topic '/camera/color/camera_info' is already configured as info"):
        read_bag(sim_bag, BagTopics(pose="/camera/color/camera_info"))


def test_streams_that_never_overlap_name_the_topics(tmp_path):
    rgb = np.zeros((12, 16, 3), np.uint8)
    path = _simple_bag(tmp_path / "o.mcap", [(IMAGE, _image(t, rgb, "rgb8")) for t in (0.1, 0.2, 0.3)],
                       pose_times=[100.1, 100.2])
    with pytest.raises(BagError, match=r"none of the 3 /rgb images could be matched.*/pose \[100.100, 100.200\] s.*/rgb \[0.100, 0.300\] s"):
        read_bag(path, POSED)


def test_truncated_and_corrupt_files_keep_what_was_read(capture, tmp_path):
    scene, frames = capture
    path = tmp_path / "full.mcap"
    write_bag(path, frames, SIM_TOPICS, chunk_size=4096, compression="none")
    full, _ = read_bag(path, SIM_TOPICS)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    dataset = StreamingDataset()
    with pytest.raises(BagReadError, match=r"truncated or corrupt file after \d+ messages \(\d+ frames kept\)") as info:
        read_bag(cut, SIM_TOPICS, dataset=dataset)
    error = info.value
    assert error.messages_read > 0 and 0 < len(error.frames) < len(full) and len(dataset) == len(error.frames)
    for kept, reference in zip(error.frames, full):
        torch.testing.assert_close(kept.c2w, reference.c2w)
        torch.testing.assert_close(kept.rgb, reference.rgb)
    corrupt = bytearray(data)
    middle = data.find(b"rgb8", len(data) // 3)  # inside an image message of a chunk: its CRC fails
    corrupt[middle + 16:middle + 80] = bytes(64)
    bad = tmp_path / "corrupt.mcap"
    bad.write_bytes(bytes(corrupt))
    with pytest.raises(BagReadError, match="after"):
        read_bag(bad, SIM_TOPICS)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not an mcap file at all")
    with pytest.raises(BagReadError, match="after 0 messages"):
        read_bag(junk)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_bag(tmp_path / "absent.mcap")


def test_writer_rejects_bad_input(tmp_path, capture):
    _, frames = capture
    with pytest.raises(ValueError, match="depth_encoding"):
        BagWriter(tmp_path / "x.mcap", depth_encoding="8UC1")
    with BagWriter(tmp_path / "y.mcap") as writer:
        bad = frames[0]
        with pytest.raises(ValueError, match="base_pose"):
            writer.write_frame(bad, base_pose=[0, 0, 0, 0, 0, float("nan")])
        with pytest.raises(TypeError, match="PosedFrame"):
            writer.write_frame("frame")
    with pytest.raises(ValueError, match="unknown keys"):
        to_config(BagTopics, {"imgae": "/x"})
