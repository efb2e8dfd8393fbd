"""Lens undistortion against an independent numpy twin of the OPENCV forward model."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from PIL import Image

from tests.helpers import all_devices
from vista.data import Distortion, load_dataset
from vista.data.undistort import distort_points, sampling_grid, undistort_points, undistorted_camera

COEFFS = {"k1": -0.21, "k2": 0.06, "p1": 0.0012, "p2": -0.0018}


def _distort_numpy(x, y, k1=0.0, k2=0.0, k3=0.0, k4=0.0, p1=0.0, p2=0.0):
    """OpenCV's published model, written independently of vista.data.undistort."""
    r2 = x**2 + y**2
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3 + k4 * r2**4
    return (
        x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x**2),
        y * radial + p1 * (r2 + 2 * y**2) + 2 * p2 * x * y,
    )


def test_forward_model_matches_twin_and_newton_inverts_it():
    d = Distortion(k3=0.01, k4=-0.002, **COEFFS)
    rng = np.random.default_rng(1)
    xy = rng.uniform(-0.6, 0.6, (500, 2))
    xd, yd = _distort_numpy(xy[:, 0], xy[:, 1], k3=0.01, k4=-0.002, **COEFFS)
    forward = distort_points(torch.tensor(xy), d).numpy()
    np.testing.assert_allclose(forward, np.stack([xd, yd], -1), atol=1e-13)
    back = undistort_points(torch.tensor(np.stack([xd, yd], -1)), d).numpy()
    np.testing.assert_allclose(back, xy, atol=1e-10)


def test_new_camera_samples_only_inside_the_source_and_is_tight():
    K = torch.tensor([[90.0, 0.0, 81.0], [0.0, 92.0, 59.0], [0.0, 0.0, 1.0]])
    for coefficients in (COEFFS, {"k1": 0.15, "k2": 0.02, "p1": -0.001, "p2": 0.0}):
        d = Distortion(**coefficients)
        K_new = undistorted_camera(K, 160, 120, d)
        # Principal point and aspect ratio kept.
        assert float(K_new[0, 2]) == 81.0 and float(K_new[1, 2]) == 59.0
        assert abs(float(K_new[0, 0] / K_new[1, 1]) - 90.0 / 92.0) < 1e-9
        # Border of the output (pixel edges) maps inside the distorted image; some of it touches the edge.
        u = np.concatenate([np.linspace(0, 160, 200), np.full(200, 160.0), np.linspace(0, 160, 200), np.zeros(200)])
        v = np.concatenate([np.zeros(200), np.linspace(0, 120, 200), np.full(200, 120.0), np.linspace(0, 120, 200)])
        k = K_new.double().numpy()
        xd, yd = _distort_numpy((u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], **coefficients)
        us, vs = 90.0 * xd + 81.0, 92.0 * yd + 59.0
        margin = np.minimum.reduce([us, 160 - us, vs, 120 - vs])
        assert margin.min() > -1e-6
        assert margin.min() < 0.05
        grid = sampling_grid(K, K_new, 160, 120, d)
        assert float(grid.abs().max()) <= 1.0
    # Barrel distortion zooms out, pincushion zooms in.
    assert float(undistorted_camera(K, 160, 120, Distortion(k1=-0.08))[0, 0]) < 90.0
    assert float(undistorted_camera(K, 160, 120, Distortion(k1=0.2))[0, 0]) > 90.0


def _blob_image(height, width, centres, sigma=1.3):
    rows, cols = np.mgrid[0:height, 0:width] + 0.5
    image = np.zeros((height, width))
    for u, v in centres:
        image += np.exp(-((cols - u) ** 2 + (rows - v) ** 2) / (2 * sigma**2))
    return np.clip(image, 0, 1)


def _fisheye_numpy(x, y, k1=0.0, k2=0.0, k3=0.0, k4=0.0):
    """OpenCV's equidistant fisheye model, written independently."""
    r = np.hypot(x, y)
    theta = np.arctan(r)
    theta_d = theta * (1 + k1 * theta**2 + k2 * theta**4 + k3 * theta**6 + k4 * theta**8)
    return x * theta_d / r, y * theta_d / r


FISHEYE = {"k1": 0.08, "k2": -0.02, "k3": 0.004, "k4": 0.0}
MODELS = {
    "OPENCV": (COEFFS, lambda x, y: _distort_numpy(x, y, **COEFFS)),
    "OPENCV_FISHEYE": (FISHEYE, lambda x, y: _fisheye_numpy(x, y, **FISHEYE)),
}


def test_fisheye_forward_matches_twin_and_inverts():
    d = Distortion(fisheye=True, **FISHEYE)
    xy = np.random.default_rng(2).uniform(-1.5, 1.5, (400, 2))
    xd, yd = _fisheye_numpy(xy[:, 0], xy[:, 1], **FISHEYE)
    np.testing.assert_allclose(distort_points(torch.tensor(xy), d).numpy(), np.stack([xd, yd], -1), atol=1e-13)
    back = undistort_points(torch.tensor(np.stack([xd, yd], -1)), d).numpy()
    np.testing.assert_allclose(back, xy, atol=1e-9)


@pytest.mark.parametrize("model", sorted(MODELS))
def test_resampled_image_puts_content_where_the_forward_model_says(tmp_path, model):
    """Blobs drawn at the distorted positions of known rays end up, after loading, at the
    projection of those rays with the loaded (undistorted) intrinsics."""
    height, width = 120, 160
    fx, fy, cx, cy = 95.0, 96.0, 80.7, 60.2
    # Normalised undistorted coordinates on a grid (blobs ~18 px apart, far from overlapping).
    gx, gy = np.meshgrid(np.linspace(-0.6, 0.6, 7), np.linspace(-0.45, 0.45, 5))
    rays = np.stack([gx.ravel(), gy.ravel()], -1) + 0.013
    coefficients, forward = MODELS[model]
    xd, yd = forward(rays[:, 0], rays[:, 1])
    distorted_px = np.stack([fx * xd + cx, fy * yd + cy], -1)
    gray = (_blob_image(height, width, distorted_px) * 255).round().astype(np.uint8)
    Image.fromarray(np.repeat(gray[..., None], 3, -1)).save(tmp_path / "img.png")
    frame = {"file_path": "img.png", "transform_matrix": np.eye(4).tolist()}
    content = {"camera_model": model, "fl_x": fx, "fl_y": fy, "cx": cx, "cy": cy, "w": width, "h": height,
               **coefficients, "frames": [frame]}
    (tmp_path / "transforms.json").write_text(json.dumps(content))

    loaded = load_dataset(tmp_path, split="all")[0]
    assert (loaded.height, loaded.width) == (height, width)
    K = loaded.K.double().numpy()
    expected = np.stack([K[0, 0] * rays[:, 0] + K[0, 2], K[1, 1] * rays[:, 1] + K[1, 2]], -1)
    # Undistortion moves content by more than a pixel: the check below could not pass without it.
    assert np.median(np.linalg.norm(expected - distorted_px, axis=1)) > 1.0
    image = loaded.rgb[..., 0].double().numpy()
    rows, cols = np.mgrid[0:height, 0:width] + 0.5
    errors = []
    for (u, v) in expected:
        window = (np.abs(cols - u) < 4) & (np.abs(rows - v) < 4)
        weights = image * window
        centroid = np.array([(weights * cols).sum(), (weights * rows).sum()]) / weights.sum()
        errors.append(np.linalg.norm(centroid - [u, v]))
    assert max(errors) < 0.15


def test_unsupported_camera_model_is_refused(tmp_path):
    Image.fromarray(np.zeros((4, 6, 3), np.uint8)).save(tmp_path / "a.png")
    content = {"camera_model": "FISHEYE624", "fl_x": 3.0, "k1": 0.1, "w": 6, "h": 4,
               "frames": [{"file_path": "a.png", "transform_matrix": np.eye(4).tolist()}]}
    (tmp_path / "transforms.json").write_text(json.dumps(content))
    with pytest.raises(ValueError, match="camera_model 'FISHEYE624' is not supported"):
        load_dataset(tmp_path, split="all")
    content.update(camera_model="OPENCV_FISHEYE", p1=0.01)
    (tmp_path / "transforms.json").write_text(json.dumps(content))
    with pytest.raises(ValueError, match="OPENCV_FISHEYE has no p1"):
        load_dataset(tmp_path, split="all")


def test_non_invertible_distortion_is_refused():
    K = torch.tensor([[90.0, 0.0, 81.0], [0.0, 92.0, 59.0], [0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="cannot be inverted"):
        undistorted_camera(K, 160, 120, Distortion(k1=-0.4))


@all_devices
def test_resampling_device_gives_the_cpu_result(tmp_path, device):
    rng = np.random.default_rng(5)
    Image.fromarray(rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)).save(tmp_path / "img.png")
    Image.fromarray(rng.integers(0, 9, (30, 40)).astype(np.uint16)).save(tmp_path / "lab.png")
    frame = {"file_path": "img.png", "label_file_path": "lab.png", "transform_matrix": np.eye(4).tolist()}
    content = {"fl_x": 30.0, "fl_y": 31.0, "cx": 20.2, "cy": 14.9, **COEFFS, "frames": [frame]}
    (tmp_path / "transforms.json").write_text(json.dumps(content))
    cpu = load_dataset(tmp_path, split="all", downscale=2, device="cpu")[0]
    other = load_dataset(tmp_path, split="all", downscale=2, device=device)[0]
    assert other.rgb.device.type == "cpu"  # frames live on the CPU whatever device resampled them
    torch.testing.assert_close(other.rgb, cpu.rgb, atol=1e-5, rtol=0)
    assert torch.equal(other.labels, cpu.labels)
    torch.testing.assert_close(other.K, cpu.K)


def test_depth_and_labels_are_resampled_nearest(tmp_path):
    """Undistortion never blends depths or label ids: every output value is an input value, and
    a pixel's depth and label come from the same source pixel."""
    rng = np.random.default_rng(7)
    height, width = 30, 40
    source = rng.permutation(height * width).reshape(height, width)  # unique value per pixel
    Image.fromarray(np.zeros((height, width, 3), np.uint8)).save(tmp_path / "img.png")
    Image.fromarray((source + 1000).astype(np.uint16)).save(tmp_path / "depth.png")
    Image.fromarray(source.astype(np.uint16)).save(tmp_path / "lab.png")
    frame = {"file_path": "img.png", "depth_file_path": "depth.png", "label_file_path": "lab.png",
             "transform_matrix": np.eye(4).tolist()}
    content = {"fl_x": 30.0, "fl_y": 31.0, "cx": 20.2, "cy": 14.9, **COEFFS, "frames": [frame]}
    (tmp_path / "transforms.json").write_text(json.dumps(content))
    loaded = load_dataset(tmp_path, split="all")[0]
    labels = loaded.labels.numpy()
    np.testing.assert_allclose(loaded.depth.numpy(), (labels + 1000) * 1e-3, rtol=0, atol=1e-6)
    # The source pixel of output (i, j) by the forward model, rounded: that is its label.
    K = loaded.K.double().numpy()
    rows, cols = np.mgrid[0:height, 0:width] + 0.5
    xd, yd = _distort_numpy((cols - K[0, 2]) / K[0, 0], (rows - K[1, 2]) / K[1, 1], **COEFFS)
    src_col = np.clip(np.floor(30.0 * xd + 20.2), 0, width - 1).astype(int)
    src_row = np.clip(np.floor(31.0 * yd + 14.9), 0, height - 1).astype(int)
    agree = labels == source[src_row, src_col]
    assert agree.mean() > 0.99  # ties at exact pixel boundaries may round either way
