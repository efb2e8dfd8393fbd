"""Point PLY files, nerfstudio folders with ply_file_path (SfM points), and pools of mixed cameras."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from vista.data.pointcloud import read_point_ply, write_point_ply
from vista.study.configs import compose
from vista.study.nbv import run
from vista.study.nbv.study import make_trainer
from vista.study.nbv.views import camera_batch, load_views


def _frames(count: int = 10, width: int = 32, height: int = 24):
    from vista.sim.capture import candidate_poses, render_frames
    from vista.cameras import Cameras
    from vista.geometry import intrinsics_from_fov
    from vista.sim.scene import make_scene

    scene = make_scene("default", seed=0)
    K = intrinsics_from_fov(70.0, width, height)
    return scene, render_frames(scene, Cameras(K, candidate_poses(scene, count, seed=0), width, height), device="cpu")


def test_point_ply_round_trip_binary_and_ascii(tmp_path):
    rng = np.random.default_rng(0)
    points = rng.normal(size=(50, 3)).astype(np.float32)
    colors = rng.uniform(size=(50, 3))
    write_point_ply(tmp_path / "a.ply", points, colors)
    got_points, got_colors = read_point_ply(tmp_path / "a.ply")
    np.testing.assert_array_equal(got_points, points)
    np.testing.assert_allclose(got_colors, np.round(colors * 255) / 255, atol=1e-6)  # 8-bit colours
    # An ASCII file as COLMAP / Open3D write it, with an extra property and a face element after.
    lines = ["ply", "format ascii 1.0", "comment made by hand", "element vertex 3", "property double x", "property double y",
             "property double z", "property float nx", "property uchar red", "property uchar green", "property uchar blue",
             "element face 0", "property list uchar int vertex_indices", "end_header",
             "1 2 3 0 255 0 0", "4 5 6 0 0 255 0", "-1 -2 -3.5 0 0 0 255"]
    (tmp_path / "b.ply").write_text("\n".join(lines) + "\n")
    got_points, got_colors = read_point_ply(tmp_path / "b.ply")
    np.testing.assert_array_equal(got_points, [[1, 2, 3], [4, 5, 6], [-1, -2, -3.5]])
    np.testing.assert_array_equal(got_colors, np.eye(3))
    write_point_ply(tmp_path / "c.ply", points)
    assert read_point_ply(tmp_path / "c.ply")[1] is None
    (tmp_path / "d.ply").write_text("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n")
    with pytest.raises(ValueError, match=r"vertex properties \['y', 'z'\] are missing"):
        read_point_ply(tmp_path / "d.ply")
    with pytest.raises(FileNotFoundError, match="no PLY file"):
        read_point_ply(tmp_path / "none.ply")


def test_a_nerfstudio_folder_with_ply_file_path_starts_from_its_points(tmp_path):
    from vista.data.nerfstudio import save_nerfstudio

    scene, frames = _frames()
    folder = tmp_path / "capture"
    save_nerfstudio(frames, folder)
    points = np.random.default_rng(1).uniform(-1.0, 1.0, size=(120, 3)).astype(np.float32)
    colors = np.random.default_rng(2).uniform(size=(120, 3))
    write_point_ply(folder / "sparse_pc.ply", points, colors)
    transforms = json.loads((folder / "transforms.json").read_text())
    transforms["ply_file_path"] = "sparse_pc.ply"
    (folder / "transforms.json").write_text(json.dumps(transforms))
    overrides = ["+preset=tiny", "device=cpu", "dataset=nerfstudio", f"dataset.path={folder}", "data.downscale=1",
                 "method=[uniform]", "log.rerun=false", "log.splat=false"]
    cfg = compose("nbv", overrides)
    views = load_views(cfg, "cpu")
    np.testing.assert_array_equal(views.points[0], points)
    trainer = make_trainer(cfg, views.pool[:2], "cpu", 0, views.points)
    torch.testing.assert_close(trainer.model.means.detach(), torch.as_tensor(points))
    torch.testing.assert_close(trainer.model.colors().detach(),
                               torch.as_tensor(np.round(colors * 255) / 255, dtype=torch.float32), atol=1e-5, rtol=0)
    data = run(cfg, tmp_path / "out")
    assert data["trials"][0]["init_points"] == 120
    # Without the switch the splat starts from the folder's depth (these frames are RGB-D), and
    # with data.use_depth=false too from random points in the cameras' box.
    plain = load_views(compose("nbv", overrides + ["dataset.points=false"]), "cpu")
    assert plain.points is None
    stride = cfg.splat.train.init_stride
    expected = sum(int((f.depth[::stride, ::stride] > 0).sum()) for f in plain.pool[:2])
    assert 0 < len(make_trainer(cfg, plain.pool[:2], "cpu", 0, plain.points).model) == expected
    rgb = load_views(compose("nbv", overrides + ["dataset.points=false", "data.use_depth=false"]), "cpu")
    assert rgb.points is None and all(f.depth is None for f in rgb.pool)
    assert len(make_trainer(cfg, rgb.pool[:2], "cpu", 0, rgb.points).model) == cfg.splat.train.init_random_count


def test_a_pool_of_mixed_cameras_is_refused_with_the_reason():
    _, frames = _frames(3)
    K = frames[1].K.clone()
    K[0, 0] *= 1.5
    mixed = [frames[0], dataclasses.replace(frames[1], K=K), frames[2]]
    with pytest.raises(ValueError, match=r"frames 'frame_00000' .* and 'frame_00001' .* have different cameras.*one pinhole model per batch"):
        camera_batch(mixed)
    assert len(camera_batch(frames)) == 3
