"""save_nerfstudio -> load_dataset round trips, downscaling, label tables and splits."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from PIL import Image

from vista.data import PosedFrame, load_dataset, load_label_table, save_nerfstudio
from vista.geometry import look_at


def _frames(count: int, height: int = 12, width: int = 16, seed: int = 0, shared_K: bool = True) -> list[PosedFrame]:
    rng = np.random.default_rng(seed)
    eyes = rng.uniform(-3.0, 3.0, (count, 3))
    targets = eyes + rng.normal(size=(count, 3))
    poses = look_at(torch.tensor(eyes), torch.tensor(targets)).float()
    frames = []
    for index in range(count):
        scale = 1.0 if shared_K else 1.0 + 0.1 * index
        K = torch.tensor([[20.0 * scale, 0.0, 8.25], [0.0, 21.5 * scale, 5.75], [0.0, 0.0, 1.0]])
        depth = rng.uniform(0.3, 12.0, (height, width)).astype(np.float32)
        depth[rng.random((height, width)) < 0.2] = 0.0  # no measurement
        frames.append(
            PosedFrame(
                rgb=rng.random((height, width, 3), dtype=np.float32),
                K=K,
                c2w=poses[index],
                depth=depth,
                timestamp=0.1 * index,
                labels=rng.integers(0, 40000, (height, width)),
                name=f"view{index}",
            )
        )
    return frames


def test_round_trip_poses_intrinsics_depth_labels(tmp_path):
    frames = _frames(5)
    table = {0: {"name": "nothing", "description": "empty space"}, 3: {"name": "sofa", "description": "a red sofa"}}
    path = save_nerfstudio(frames, tmp_path / "capture", label_table=table)
    assert path == tmp_path / "capture" / "transforms.json"
    loaded = load_dataset(tmp_path / "capture", split="all")
    assert len(loaded) == len(frames)
    for original, back in zip(frames, loaded):
        assert back.name == original.name
        torch.testing.assert_close(back.c2w, original.c2w, atol=1e-6, rtol=0)
        torch.testing.assert_close(back.K, original.K, atol=1e-6, rtol=0)
        assert abs(back.timestamp - original.timestamp) < 1e-12
        # 8-bit colour: within half a quantisation step.
        assert float((back.rgb - original.rgb).abs().max()) <= 0.5 / 255 + 1e-6
        assert back.depth is not None and back.labels is not None
        assert float((back.depth - original.depth).abs().max()) <= 0.5e-3 + 1e-6
        assert torch.equal(back.depth == 0, original.depth == 0)
        assert torch.equal(back.labels, original.labels)
    assert load_label_table(tmp_path / "capture") == table


def test_written_transforms_are_opengl_and_opencv_model(tmp_path):
    frames = _frames(2)
    save_nerfstudio(frames, tmp_path)
    content = json.loads((tmp_path / "transforms.json").read_text())
    assert content["camera_model"] == "OPENCV"
    assert all(content[key] == 0.0 for key in ("k1", "k2", "p1", "p2"))
    assert (content["w"], content["h"], content["fl_x"], content["cx"]) == (16, 12, 20.0, 8.25)
    # OpenGL camera axes: x right, y up, z backwards = OpenCV columns (x, -y, -z).
    gl = np.array(content["frames"][1]["transform_matrix"])
    cv = frames[1].c2w.double().numpy()
    np.testing.assert_allclose(gl[:3, 0], cv[:3, 0], atol=1e-7)
    np.testing.assert_allclose(gl[:3, 1], -cv[:3, 1], atol=1e-7)
    np.testing.assert_allclose(gl[:3, 2], -cv[:3, 2], atol=1e-7)
    np.testing.assert_allclose(gl[:3, 3], cv[:3, 3], atol=1e-7)
    depth_png = np.asarray(Image.open(tmp_path / content["frames"][0]["depth_file_path"]))
    assert depth_png.dtype == np.uint16  # 16-bit millimetres
    np.testing.assert_array_equal(depth_png, np.rint(frames[0].depth.double().numpy() * 1000).astype(np.uint16))
    assert not list(tmp_path.rglob("*.tmp*"))  # atomic writes leave no temp files


def test_round_trip_per_frame_intrinsics_and_no_depth(tmp_path):
    frames = [PosedFrame(rgb=f.rgb, K=f.K, c2w=f.c2w, name=f.name) for f in _frames(3, shared_K=False)]
    save_nerfstudio(frames, tmp_path)
    content = json.loads((tmp_path / "transforms.json").read_text())
    assert "fl_x" not in content and "fl_x" in content["frames"][2]
    loaded = load_dataset(tmp_path, split="all")
    for original, back in zip(frames, loaded):
        torch.testing.assert_close(back.K, original.K, atol=1e-6, rtol=0)
        assert back.depth is None and back.labels is None


def test_label_table_objects_with_to_json(tmp_path):
    class Table:
        def to_json(self):
            return json.dumps({"labels": [{"id": 7, "name": "ladder", "description": "a wooden step ladder"}]})

    save_nerfstudio(_frames(1), tmp_path, label_table=Table())
    assert load_label_table(tmp_path / "labels.json") == {7: {"name": "ladder", "description": "a wooden step ladder"}}
    with pytest.raises(ValueError, match="label_table"):
        save_nerfstudio(_frames(1), tmp_path / "bad", label_table={"x": {"name": "a"}})
    with pytest.raises(ValueError, match="appears twice"):
        save_nerfstudio(_frames(1), tmp_path / "bad", label_table=[{"id": 1, "name": "a"}, {"id": 1, "name": "b"}])


def test_simulator_label_table_round_trips(tmp_path):
    labels = pytest.importorskip("vista.sim.labels")
    table = getattr(labels, "LABELS", None) or getattr(labels, "DEFAULT_LABELS", None)
    if not isinstance(table, labels.LabelTable):
        pytest.skip("vista.sim.labels has no module-level LabelTable")
    save_nerfstudio(_frames(1), tmp_path, label_table=table)
    assert labels.LabelTable.from_json((tmp_path / "labels.json").read_text()) == table
    assert load_label_table(tmp_path) == {k: {"name": v.name, "description": v.description} for k, v in table.items()}


def test_far_depth_becomes_no_depth_and_bad_labels_raise(tmp_path):
    frame = _frames(1)[0]
    frame.depth[0, 0] = 70.0  # beyond 65.535 m of 16-bit millimetres
    save_nerfstudio([frame], tmp_path)
    assert float(load_dataset(tmp_path, split="all")[0].depth[0, 0]) == 0.0
    frame.labels[0, 0] = 70000
    with pytest.raises(ValueError, match="labels"):
        save_nerfstudio([frame], tmp_path / "b")
    with pytest.raises(ValueError, match="frames"):
        save_nerfstudio([], tmp_path / "c")


def test_downscale_area_colour_nearest_depth_and_intrinsics(tmp_path):
    frames = _frames(1, height=13, width=18)  # not multiples of 4: trailing rows / columns dropped
    save_nerfstudio(frames, tmp_path)
    full = load_dataset(tmp_path, split="all")[0]
    small = load_dataset(tmp_path, split="all", downscale=4)[0]
    assert (small.height, small.width) == (3, 4)
    expected = full.rgb[:12, :16].numpy().reshape(3, 4, 4, 4, 3).mean(axis=(1, 3))
    np.testing.assert_allclose(small.rgb.numpy(), expected, atol=1e-6)
    np.testing.assert_array_equal(small.depth.numpy(), full.depth.numpy()[2:12:4, 2:16:4])
    np.testing.assert_array_equal(small.labels.numpy(), full.labels.numpy()[2:12:4, 2:16:4])
    torch.testing.assert_close(small.K[:2], full.K[:2] / 4)
    # Pixel-centre convention: a point at the centre of full-res block (bi, bj) projects onto
    # the centre of small pixel (bi, bj) with the scaled intrinsics.
    ray = torch.linalg.inv(full.K.double()) @ torch.tensor([4 * 1 + 2.0, 4 * 2 + 2.0, 1.0], dtype=torch.float64)
    pixel = small.K.double() @ ray
    torch.testing.assert_close(pixel[:2] / pixel[2], torch.tensor([1.5, 2.5], dtype=torch.float64))


def test_nerfstudio_default_splits_every_eighth(tmp_path):
    frames = _frames(17, height=4, width=4)
    save_nerfstudio(frames, tmp_path)
    names = [f.name for f in frames]
    assert [f.name for f in load_dataset(tmp_path, split="test")] == [names[0], names[8], names[16]]
    assert [f.name for f in load_dataset(tmp_path, split="train")] == [n for i, n in enumerate(names) if i % 8]
    assert len(load_dataset(tmp_path, split="all")) == 17


def test_nerfstudio_split_lists(tmp_path):
    save_nerfstudio(_frames(4, height=4, width=4), tmp_path)
    content = json.loads((tmp_path / "transforms.json").read_text())
    content["train_filenames"] = ["images/frame_00001.png", "images/frame_00003.png"]
    content["test_filenames"] = ["images/frame_00000.png"]
    (tmp_path / "transforms.json").write_text(json.dumps(content))
    assert [f.name for f in load_dataset(tmp_path, split="train")] == ["view1", "view3"]
    assert [f.name for f in load_dataset(tmp_path, split="test")] == ["view0"]
    with pytest.raises(ValueError, match="split='val'"):
        load_dataset(tmp_path, split="val")


def test_depth_unit_scale_factor_and_npy_depth(tmp_path):
    raw = np.arange(24, dtype=np.uint16).reshape(4, 6) * 250
    Image.fromarray(np.zeros((4, 6, 3), np.uint8)).save(tmp_path / "a.png")
    Image.fromarray(raw).save(tmp_path / "a_depth.png")
    metres = np.linspace(0.5, 3.0, 24, dtype=np.float32).reshape(4, 6)
    np.save(tmp_path / "b_depth.npy", metres)
    frames = [
        {"file_path": "a.png", "depth_file_path": "a_depth.png", "transform_matrix": np.eye(4).tolist()},
        {"file_path": "b.png", "depth_file_path": "b_depth.npy", "transform_matrix": np.eye(4).tolist()},
    ]
    Image.fromarray(np.zeros((4, 6, 3), np.uint8)).save(tmp_path / "b.png")
    content = {"fl_x": 5.0, "depth_unit_scale_factor": 1e-4, "frames": frames}
    (tmp_path / "transforms.json").write_text(json.dumps(content))
    a, b = load_dataset(tmp_path, split="all")
    np.testing.assert_allclose(a.depth.numpy(), raw * 1e-4, rtol=1e-6)
    np.testing.assert_array_equal(b.depth.numpy(), metres)
    # Missing depth file: named in the error.
    frames[1]["depth_file_path"] = "nowhere.png"
    (tmp_path / "transforms.json").write_text(json.dumps(content))
    with pytest.raises(FileNotFoundError, match="depth file .*nowhere.png"):
        load_dataset(tmp_path, split="all")
