"""load_dataset on the reference sets (fox, lego), Blender compositing and bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from PIL import Image

from tests.helpers import shared_data
from vista.data import load_dataset

_GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])


@pytest.fixture(scope="module")
def fox_all():
    return load_dataset(shared_data("fox"), split="all", downscale=8)


def test_fox_counts_sizes_intrinsics_and_poses(fox_all):
    root = shared_data("fox")
    content = json.loads((root / "transforms.json").read_text())
    present = [f for f in content["frames"] if (root / f["file_path"]).is_file()]
    assert len(fox_all) == len(present) == 50
    assert all((frame.height, frame.width) == (240, 135) for frame in fox_all)
    names = [frame.name for frame in fox_all]
    assert names == sorted(names) and names[0] == "0001" and names[-1] == "0115"
    # Undistorted camera: principal point kept, focal lengths scaled by one factor >= 1
    # (fox has pincushion k1 > 0), then divided by the downscale factor.
    K = fox_all[0].K.double()
    assert abs(float(K[0, 2]) - content["cx"] / 8) < 1e-4 and abs(float(K[1, 2]) - content["cy"] / 8) < 1e-4
    scale_x, scale_y = float(K[0, 0]) * 8 / content["fl_x"], float(K[1, 1]) * 8 / content["fl_y"]
    assert abs(scale_x - scale_y) < 1e-6 and 1.0 < scale_x < 1.05
    by_name = {f["file_path"].split("/")[-1][:-4]: f for f in content["frames"]}
    for frame in fox_all[::10]:
        expected = np.asarray(by_name[frame.name]["transform_matrix"]) @ _GL_TO_CV
        np.testing.assert_allclose(frame.c2w.double().numpy(), expected, atol=1e-6)
    # Real content, not a constant fill.
    assert float(fox_all[0].rgb.std()) > 0.05


def test_fox_splits_every_eighth(fox_all):
    test = load_dataset(shared_data("fox"), split="test", downscale=8)
    assert [f.name for f in test] == [f.name for f in fox_all[::8]]
    assert len(test) == 7
    torch.testing.assert_close(test[1].rgb, fox_all[8].rgb)


def test_lego_counts_sizes_background_and_focal():
    root = shared_data("lego")
    train = load_dataset(root, split="train", downscale=8)
    test = load_dataset(root, split="test", downscale=8, background=(0.0, 0.0, 0.0))
    assert (len(train), len(test)) == (100, 50)
    assert all((frame.height, frame.width) == (100, 100) for frame in train + test)
    angle = json.loads((root / "transforms_train.json").read_text())["camera_angle_x"]
    focal = 0.5 * 800 / math.tan(0.5 * angle) / 8
    torch.testing.assert_close(train[0].K, torch.tensor([[focal, 0, 50.0], [0, focal, 50.0], [0, 0, 1.0]]))
    # The corner is transparent in NeRF-synthetic: white on the default, black on (0, 0, 0).
    assert torch.all(train[0].rgb[0, 0] == 1.0) and torch.all(test[0].rgb[0, 0] == 0.0)
    assert [f.name for f in train[:3]] == ["r_0", "r_1", "r_2"]


def _write_blender(root, rgba, angle=0.9, split="train"):
    root.mkdir(parents=True, exist_ok=True)
    (root / split).mkdir(exist_ok=True)
    Image.fromarray(rgba, mode="RGBA").save(root / split / "r_0.png")
    frame = {"file_path": f"./{split}/r_0", "transform_matrix": np.eye(4).tolist()}
    (root / f"transforms_{split}.json").write_text(json.dumps({"camera_angle_x": angle, "frames": [frame]}))


def test_blender_compositing_is_exact(tmp_path):
    rng = np.random.default_rng(0)
    rgba = rng.integers(0, 256, (5, 7, 4), dtype=np.uint8)
    rgba[0, 0, 3], rgba[0, 1, 3] = 0, 255
    _write_blender(tmp_path, rgba)
    background = (0.2, 0.4, 0.6)
    frame = load_dataset(tmp_path, split="train", background=background)[0]
    alpha = rgba[..., 3:4] / 255.0
    expected = rgba[..., :3] / 255.0 * alpha + np.asarray(background) * (1 - alpha)
    np.testing.assert_allclose(frame.rgb.numpy(), expected, atol=1e-6)
    np.testing.assert_allclose(frame.rgb[0, 0].numpy(), background, atol=1e-7)
    assert float(frame.K[0, 0]) == pytest.approx(3.5 / math.tan(0.45))


def test_blender_all_concatenates_splits_in_order(tmp_path):
    rgba = np.full((4, 4, 4), 255, np.uint8)
    _write_blender(tmp_path, rgba, split="test")
    _write_blender(tmp_path, rgba, split="train")
    frames = load_dataset(tmp_path, split="all")
    assert [f.name for f in frames] == ["train/r_0", "test/r_0"]


# -- bad input ---------------------------------------------------------------------------------


def _write_nerfstudio(root, frames, **top):
    root.mkdir(parents=True, exist_ok=True)
    entries = []
    for index, (size, pose) in enumerate(frames):
        Image.fromarray(np.zeros(size + (3,), np.uint8)).save(root / f"{index}.png")
        entries.append({"file_path": f"{index}.png", "transform_matrix": pose})
    content = {"fl_x": 10.0, **top, "frames": entries}
    (root / "transforms.json").write_text(json.dumps(content))
    return root


def test_missing_folder_file_and_image(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        load_dataset(tmp_path / "nowhere")
    with pytest.raises(FileNotFoundError, match="transforms"):
        load_dataset(tmp_path)
    root = _write_nerfstudio(tmp_path / "ns", [((4, 6), np.eye(4).tolist())] * 2)
    (root / "1.png").unlink()
    with pytest.raises(FileNotFoundError, match="1.png"):
        load_dataset(root, split="all", missing_images="error")
    assert len(load_dataset(root, split="all")) == 1  # skipped with a warning by default
    (root / "0.png").unlink()
    with pytest.raises(FileNotFoundError, match="0.png"):
        load_dataset(root, split="all")


def test_malformed_json_names_file_and_position(tmp_path):
    (tmp_path / "transforms.json").write_text('{"fl_x": 10,\n "frames": [}')
    with pytest.raises(ValueError, match=r"transforms.json.*line 2, column 13"):
        load_dataset(tmp_path)
    (tmp_path / "transforms.json").write_text('{"frames": [{"file_path": "a.png"}]}')
    with pytest.raises(ValueError, match="transform_matrix"):
        load_dataset(tmp_path)


def test_inconsistent_image_sizes(tmp_path):
    root = _write_nerfstudio(tmp_path / "a", [((4, 6), np.eye(4).tolist()), ((5, 6), np.eye(4).tolist())])
    with pytest.raises(ValueError, match="inconsistent image sizes"):
        load_dataset(root, split="all")
    root = _write_nerfstudio(tmp_path / "b", [((4, 6), np.eye(4).tolist())], w=8, h=4)
    with pytest.raises(ValueError, match=r"inconsistent image sizes.*0\.png"):
        load_dataset(root, split="all")
    root = _write_nerfstudio(tmp_path / "c", [((4, 6), np.eye(4).tolist())])
    content = json.loads((root / "transforms.json").read_text())
    content["frames"][0]["depth_file_path"] = "d.png"
    Image.fromarray(np.zeros((3, 6), np.uint16)).save(root / "d.png")
    (root / "transforms.json").write_text(json.dumps(content))
    with pytest.raises(ValueError, match=r"inconsistent image sizes: depth"):
        load_dataset(root, split="all")


def test_nan_pose_names_the_frame(tmp_path):
    pose = np.eye(4)
    pose[1, 3] = np.nan
    root = _write_nerfstudio(tmp_path, [((4, 6), np.eye(4).tolist()), ((4, 6), pose.tolist())])
    with pytest.raises(ValueError, match=r"frame '1.png'.*NaN"):
        load_dataset(root, split="all")
    root = _write_nerfstudio(tmp_path / "scaled", [((4, 6), (2.0 * np.eye(4)).tolist())])
    with pytest.raises(ValueError, match=r"frame '0.png'.*not a rigid"):
        load_dataset(root, split="all")


def test_unknown_camera_model_split_and_arguments(tmp_path):
    root = _write_nerfstudio(tmp_path / "ns", [((4, 6), np.eye(4).tolist())], camera_model="EQUIRECTANGULAR")
    with pytest.raises(ValueError, match="camera_model 'EQUIRECTANGULAR'.*supported"):
        load_dataset(root, split="all")
    _write_blender(tmp_path / "bl", np.zeros((4, 4, 4), np.uint8))
    with pytest.raises(ValueError, match=r"split='val'.*available splits: \['train'\]"):
        load_dataset(tmp_path / "bl", split="val")
    with pytest.raises(ValueError, match="downscale"):
        load_dataset(tmp_path / "bl", downscale=0)
    with pytest.raises(ValueError, match="downscale"):
        load_dataset(tmp_path / "bl", downscale=1.5)
    with pytest.raises(ValueError, match="background"):
        load_dataset(tmp_path / "bl", background=(1.0, 1.0))
    with pytest.raises(ValueError, match="downscale: factor 8 is larger"):
        load_dataset(tmp_path / "bl", downscale=8)
