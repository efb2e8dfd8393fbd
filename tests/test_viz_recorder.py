"""Recorder writes an .rrd headless; read it back with Rerun's own reader and check values."""

from __future__ import annotations

import numpy as np
import pytest
from rerun.chunk import RrdReader

from vista.viz import Recorder, entities, read_blueprint_views, read_recording


def _logged(path):
    rng = np.random.default_rng(0)
    data = {
        "vertices": rng.random((6, 3)).astype(np.float32),
        "faces": np.array([[0, 1, 2], [3, 4, 5]]),
        "K": np.array([[40.0, 0.0, 15.5], [0.0, 41.0, 11.5], [0.0, 0.0, 1.0]]),
        "c2w": np.array([[0.0, 0.0, 1.0, 1.0], [-1.0, 0.0, 0.0, 2.0], [0.0, -1.0, 0.0, 1.5], [0, 0, 0, 1.0]]),
        "rgb": rng.random((24, 32, 3)).astype(np.float32),
        "depth": rng.uniform(0.5, 4.0, (24, 32)).astype(np.float32),
        "labels": rng.integers(0, 3, (24, 32)),
        "points": rng.random((50, 3)).astype(np.float32),
        "path": np.cumsum(rng.random((7, 3)), axis=0).astype(np.float32),
    }
    table = {"labels": [{"id": 0, "name": "nothing", "description": "empty"}, {"id": 2, "name": "sofa", "description": "a sofa"}]}
    with Recorder(path) as recorder:
        recorder.log_mesh(entities.SCENE, data["vertices"], data["faces"], vertex_colors=np.ones((6, 3)))
        recorder.log_camera(
            entities.CAMERA, data["K"], data["c2w"], 32, 24, rgb=data["rgb"], depth=data["depth"],
            labels=data["labels"], label_table=table, time=1.25,
        )
        recorder.log_points(entities.POINTS, data["points"], colors=[0.0, 1.0, 0.0], radii=0.02)
        recorder.log_trajectory(entities.TRAJECTORY, data["path"])
        for step in range(3):
            recorder.log_scalar("metrics/loss", 1.0 / (step + 1), step=step)
    return data


def test_recording_read_back_entities_and_values(tmp_path):
    path = tmp_path / "run.rrd"
    data = _logged(path)
    rec = read_recording(path)
    for entity in (entities.SCENE, entities.CAMERA, entities.POINTS, entities.TRAJECTORY, "metrics/loss",
                   entities.camera_image(entities.CAMERA, entities.RGB),
                   entities.camera_image(entities.CAMERA, entities.DEPTH),
                   entities.camera_image(entities.CAMERA, entities.LABELS)):
        assert entity in rec, entity
    np.testing.assert_allclose(rec[entities.POINTS]["Points3D:positions"][0], data["points"], atol=0)
    np.testing.assert_allclose(rec[entities.POINTS]["Points3D:radii"][0], np.full(50, 0.02), rtol=1e-6)
    np.testing.assert_array_equal(rec[entities.SCENE]["Mesh3D:triangle_indices"][0], data["faces"])
    np.testing.assert_allclose(rec[entities.TRAJECTORY]["LineStrips3D:strips"][0][0], data["path"])
    camera = rec[entities.CAMERA]
    # Rerun stores 3x3 matrices column-major.
    np.testing.assert_allclose(np.reshape(camera["Pinhole:image_from_camera"][0][0], (3, 3)).T, data["K"])
    np.testing.assert_allclose(camera["Pinhole:resolution"][0][0], [32, 24])
    np.testing.assert_allclose(camera["Transform3D:translation"][0][0], data["c2w"][:3, 3])
    np.testing.assert_allclose(np.reshape(camera["Transform3D:mat3x3"][0][0], (3, 3)).T, data["c2w"][:3, :3])
    assert camera["time"][0] == pytest.approx(1.25)
    classes = camera["AnnotationContext:context"][0][0]
    assert {c["class_id"]: c["class_description"]["info"]["label"] for c in classes} == {0: "nothing", 2: "sofa"}
    depth = rec[entities.camera_image(entities.CAMERA, entities.DEPTH)]
    values = np.frombuffer(bytes(depth["DepthImage:buffer"][0][0]), dtype=np.float32).reshape(24, 32)
    np.testing.assert_array_equal(values, data["depth"])
    assert depth["DepthImage:meter"][0] == [1.0]
    labels = rec[entities.camera_image(entities.CAMERA, entities.LABELS)]
    ids = np.frombuffer(bytes(labels["SegmentationImage:buffer"][0][0]), dtype=np.uint16).reshape(24, 32)
    np.testing.assert_array_equal(ids, data["labels"])
    rgb = rec[entities.camera_image(entities.CAMERA, entities.RGB)]
    pixels = np.frombuffer(bytes(rgb["Image:buffer"][0][0]), dtype=np.uint8).reshape(24, 32, 3)
    np.testing.assert_array_equal(pixels, np.round(data["rgb"] * 255).astype(np.uint8))
    loss = rec["metrics/loss"]
    assert loss["step"] == [0, 1, 2]
    np.testing.assert_allclose([row[0] for row in loss["Scalars:scalars"]], [1.0, 0.5, 1.0 / 3.0])


def test_blueprint_shows_3d_view_camera_images_and_scalars(tmp_path):
    path = tmp_path / "run.rrd"
    _logged(path)
    reader = RrdReader(path)
    assert [r.application_id for r in reader.recordings()] == ["vista"]
    assert all(b.application_id == "vista" for b in reader.blueprints())
    layouts = [
        {(v.get("kind"), v.get("origin"), tuple(v["contents"])) for v in views} for views in read_blueprint_views(path)
    ]
    camera = entities.CAMERA
    full = {
        ("3D", entities.WORLD, ("$origin/**",)),
        ("2D", camera, ("$origin/rgb",)),
        ("2D", camera, ("$origin/depth",)),
        ("2D", camera, ("$origin/labels",)),
        ("TimeSeries", "/", ("metrics/loss",)),
    }
    assert full in layouts, layouts


def test_bad_input_is_refused(tmp_path):
    with Recorder(tmp_path / "bad.rrd") as recorder:
        with pytest.raises(ValueError, match="xyz"):
            recorder.log_points(entities.POINTS, np.full((3, 3), np.nan))
        with pytest.raises(ValueError, match="rgb"):
            recorder.log_camera(entities.CAMERA, np.eye(3), np.eye(4), 4, 3, rgb=np.zeros((4, 3, 3)))
        with pytest.raises(ValueError, match="faces"):
            recorder.log_mesh(entities.SCENE, np.zeros((3, 3)), [[0, 1, 3]])
        with pytest.raises(ValueError, match="value"):
            recorder.log_scalar("metrics/x", float("inf"), step=0)
    with pytest.raises(FileNotFoundError, match="missing.rrd"):
        read_recording(tmp_path / "missing.rrd")


def test_recorders_of_one_process_get_distinct_recordings(tmp_path):
    for name in ("a.rrd", "b.rrd"):
        with Recorder(tmp_path / name) as recorder:
            recorder.log_scalar("metrics/x", 1.0, step=0)
    ids = [RrdReader(tmp_path / name).recordings()[0].recording_id for name in ("a.rrd", "b.rrd")]
    assert ids[0] != ids[1]


def test_log_frame_uses_the_frame_timestamp_and_pose(tmp_path):
    import torch

    from vista.data import PosedFrame

    c2w = torch.eye(4)
    c2w[:3, 3] = torch.tensor([1.0, -2.0, 0.5])
    frame = PosedFrame(rgb=torch.rand(3, 4, 3), K=torch.eye(3), c2w=c2w, depth=torch.ones(3, 4), timestamp=2.5)
    with Recorder(tmp_path / "f.rrd") as recorder:
        recorder.log_frame("world/robot_camera", frame)
    rec = read_recording(tmp_path / "f.rrd")
    assert rec["world/robot_camera"]["time"] == [2.5]
    np.testing.assert_allclose(rec["world/robot_camera"]["Transform3D:translation"][0][0], [1.0, -2.0, 0.5])
    assert "world/robot_camera/depth" in rec and "world/robot_camera/labels" not in rec


def test_jpeg_colour_images_are_smaller_and_close(tmp_path):
    from io import BytesIO

    from PIL import Image

    rows, cols = np.mgrid[0:96, 0:128]
    rgb = np.stack([rows / 96.0, cols / 128.0, 0.5 + 0.4 * np.sin(rows / 9.0) * np.cos(cols / 7.0)], -1)
    with Recorder(tmp_path / "jpeg.rrd", jpeg_quality=90) as recorder:
        recorder.log_camera(entities.CAMERA, np.eye(3), np.eye(4), 128, 96, rgb=rgb)
    rec = read_recording(tmp_path / "jpeg.rrd")
    blob = bytes(rec[entities.camera_image(entities.CAMERA, entities.RGB)]["EncodedImage:blob"][0][0])
    assert len(blob) < 96 * 128 * 3 / 4
    decoded = np.asarray(Image.open(BytesIO(blob)), dtype=np.float64) / 255.0
    assert np.abs(decoded - rgb).mean() < 0.01
    with pytest.raises(ValueError, match="jpeg_quality"):
        Recorder(tmp_path / "x.rrd", jpeg_quality=0)
