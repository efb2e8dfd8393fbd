"""Scripted captures, pose pools, and the capture experiment end to end through Hydra."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from tests.helpers import REPO
from vista.cameras import Cameras
from vista.geometry import intrinsics_from_fov
from vista.sim import candidate_poses, capture_frames, make_scene, render_frames, test_poses
from vista.sim.capture import capture_poses, tour_path


@pytest.fixture(scope="module")
def scene():
    return make_scene("default", seed=0)


def test_capture_frames_content_and_determinism(scene):
    frames = capture_frames(scene, num_frames=6, width=32, height=24, fov_deg=70.0, seed=1, device="cpu")
    assert len(frames) == 6
    K = intrinsics_from_fov(70.0, 32, 24)
    for frame in frames:
        assert frame.rgb.shape == (24, 32, 3) and frame.depth.shape == (24, 32) and frame.labels.shape == (24, 32)
        assert frame.labels.dtype == torch.int32 and torch.equal(frame.K, K)
        assert float(frame.rgb.min()) >= 0 and float(frame.rgb.max()) <= 1
        # Indoors every ray hits something: depth everywhere, labels never 0.
        assert (frame.depth > 0).all() and (frame.labels > 0).all()
        # Cameras at the robot's camera height (+-0.1 m) inside the floor plan, level-ish.
        assert abs(float(frame.c2w[2, 3]) - scene.layout.camera_height) <= 0.1 + 1e-6
        assert scene.clearance(frame.c2w[None, :2, 3].double().numpy())[0] > 0
    stamps = [f.timestamp for f in frames]
    assert stamps[0] == 0.0 and all(b > a for a, b in zip(stamps, stamps[1:]))
    again = capture_frames(scene, num_frames=6, width=32, height=24, fov_deg=70.0, seed=1, device="cpu")
    assert all(torch.equal(a.rgb, b.rgb) and torch.equal(a.c2w, b.c2w) for a, b in zip(frames, again))
    # Renders agree with render_frames of the same poses.
    c2w, _ = capture_poses(scene, 6, seed=1)
    direct = render_frames(scene, Cameras(K, c2w, 32, 24), device="cpu")
    assert all(torch.equal(a.depth, b.depth) for a, b in zip(frames, direct))


def test_tour_visits_every_room_on_free_cells(scene):
    path = tour_path(scene)
    grid = scene.occupancy()
    assert grid.is_free(path).all()
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    # Grid steps, except the first one from the exact start to a cell centre.
    assert steps[1:].max() <= grid.resolution * np.sqrt(2) + 1e-9
    assert steps[0] <= grid.resolution * (np.sqrt(2) + np.sqrt(0.5)) + 1e-9
    reachable = np.isfinite(grid.geodesic(scene.start_state[:2].double().numpy())) & grid.free
    centres = grid.cell_centres()
    visited = 0
    for lower, upper in scene.rooms.numpy():  # every quadrant of every room that can be reached
        middle = 0.5 * (lower + upper)
        for lo, hi in [(lower, middle), (middle, upper), ((lower[0], middle[1]), (middle[0], upper[1])),
                       ((middle[0], lower[1]), (upper[0], middle[1]))]:
            lo, hi = np.asarray(lo), np.asarray(hi)
            if reachable[((centres > lo) & (centres < hi)).all(-1)].any():
                assert ((path > lo) & (path < hi)).all(1).any()
                visited += 1
    assert visited >= 6


def test_candidate_and_test_poses_spread_disjoint_and_free(scene):
    pool = candidate_poses(scene, 200, seed=0, device="cpu")
    test = test_poses(scene, 50, seed=0, device="cpu")
    assert pool.shape == (200, 4, 4) and test.shape == (50, 4, 4)
    grid = scene.occupancy()
    for poses in (pool, test):
        xy = poses[:, :2, 3].double().numpy()
        assert (scene.clearance(xy) > scene.layout.robot_radius - grid.resolution).all()
        torch.testing.assert_close(poses[:, :3, :3].transpose(1, 2) @ poses[:, :3, :3],
                                   torch.eye(3).expand(len(poses), 3, 3), atol=1e-5, rtol=0)
    # Disjoint cells: no test camera shares a grid cell with a candidate.
    cells = lambda p: set(zip(*grid.to_cell(p[:, :2, 3].double().numpy())[:2]))  # noqa: E731
    assert not cells(pool) & cells(test)
    # Spread: both rooms used, headings cover the circle.
    in_second = (pool[:, 0, 3] > scene.layout.room_size[0]).float().mean()
    assert 0.2 < float(in_second) < 0.8
    yaw = torch.atan2(pool[:, 1, 2], pool[:, 0, 2])
    assert np.histogram(yaw.numpy(), bins=4, range=(-np.pi, np.pi))[0].min() > 20
    assert torch.equal(pool, candidate_poses(scene, 200, seed=0, device="cpu"))
    assert not torch.equal(pool, candidate_poses(scene, 200, seed=1, device="cpu"))
    with pytest.raises(ValueError, match="count"):
        candidate_poses(scene, -1, seed=0)


def _compose(overrides):
    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base="1.3"):
        return compose(config_name="capture", overrides=overrides)


def test_capture_experiment_end_to_end(tmp_path):
    from experiments.capture import run
    from vista.data import load_dataset
    from vista.viz import read_recording

    cfg = _compose(["capture.num_frames=4", "capture.width=40", "capture.height=30", "device=cpu", "seed=2"])
    summary = run(cfg, tmp_path)
    assert summary["frames"] == 4 and (tmp_path / "transforms.json").is_file() and (tmp_path / "run.rrd").is_file()
    scene = make_scene("default", seed=2)
    expected = capture_frames(scene, num_frames=4, width=40, height=30, seed=2, device="cpu")
    loaded = load_dataset(tmp_path, split="all")
    assert len(loaded) == 4
    for a, b in zip(expected, loaded):
        torch.testing.assert_close(b.c2w.double(), a.c2w.double(), atol=1e-6, rtol=0)
        torch.testing.assert_close(b.K, a.K, atol=1e-6, rtol=0)
        assert torch.equal(b.labels, a.labels)
        assert float((b.depth - a.depth).abs().max()) <= 0.5e-3 + 1e-6  # millimetre PNG
        assert float((b.rgb - a.rgb).abs().max()) <= 0.5 / 255 + 1e-6
    labels = json.loads((tmp_path / "labels.json").read_text())
    assert {"id": 5, "name": "ladder", "description": "a wooden step ladder"} in labels["labels"]
    assert json.loads((tmp_path / "results.json").read_text())["target"]["name"] == "wagon"
    from vista.sim import Scene

    assert torch.equal(Scene.load(tmp_path / "scene.json").vertices, scene.vertices)
    recording = read_recording(tmp_path / "run.rrd")
    assert "world/scene" in recording and "world/camera/rgb" in recording and "world/trajectory" in recording
    assert len(recording["world/camera/rgb"]["time"]) == 4


def test_capture_config_groups():
    cfg = _compose(["scene=hard", "scene.layout.target=ladder"])
    assert cfg.scene.name == "hard" and cfg.scene.layout.difficulty == "hard" and cfg.scene.layout.target == "ladder"
    assert cfg.capture.num_frames == 30 and cfg.capture.width == 160 and cfg.capture.height == 120


def test_capture_experiment_depth_sensor_and_layout_overrides(tmp_path):
    from experiments.capture import run
    from vista.data import load_dataset

    cfg = _compose(["capture.num_frames=2", "capture.width=24", "capture.height=18", "device=cpu", "rerun=false",
                    "depth_sensor.enabled=true", "depth_sensor.max_range=2.0", "depth_sensor.noise_std_per_m=0.0",
                    "+scene.layout.rooms=[1,1]", "+scene.layout.furniture_per_room=1", "scene.layout.target=box"])
    summary = run(cfg, tmp_path)
    assert summary["target"]["name"] == "box" and not (tmp_path / "run.rrd").exists()
    scene = make_scene("default", seed=0, rooms=(1, 1), furniture_per_room=1, target="box")
    assert summary["triangles"] == scene.faces.shape[0] and scene.rooms.shape == (1, 2, 2)
    exact = capture_frames(scene, num_frames=2, width=24, height=18, seed=0, device="cpu")
    for frame, reference in zip(load_dataset(tmp_path, split="all"), exact):
        expected = torch.where(reference.depth > 2.0, torch.zeros_like(reference.depth), reference.depth)
        assert float((frame.depth - expected).abs().max()) <= 0.5e-3 + 1e-6
        assert (reference.depth > 2.0).any()
