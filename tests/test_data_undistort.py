"""Lens undistortion against an independent numpy twin of the OPENCV forward model."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from PIL import Image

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


def test_resampled_image_puts_content_where_the_forward_model_says(tmp_path):
    """Blobs drawn at the distorted positions of known rays end up, after loading, at the
    projection of those rays with the loaded (undistorted) intrinsics."""
    height, width = 120, 160
    fx, fy, cx, cy = 95.0, 96.0, 80.7, 60.2
    # Normalised undistorted coordinates on a grid (blobs ~18 px apart, far from overlapping).
    gx, gy = np.meshgrid(np.linspace(-0.6, 0.6, 7), np.linspace(-0.45, 0.45, 5))
    rays = np.stack([gx.ravel(), gy.ravel()], -1) + 0.013
    xd, yd = _distort_numpy(rays[:, 0], rays[:, 1], **COEFFS)
    distorted_px = np.stack([fx * xd + cx, fy * yd + cy], -1)
    gray = (_blob_image(height, width, distorted_px) * 255).round().astype(np.uint8)
    Image.fromarray(np.repeat(gray[..., None], 3, -1)).save(tmp_path / "img.png")
    frame = {"file_path": "img.png", "transform_matrix": np.eye(4).tolist()}
    content = {"fl_x": fx, "fl_y": fy, "cx": cx, "cy": cy, "w": width, "h": height, **COEFFS, "frames": [frame]}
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
    content = {"camera_model": "OPENCV_FISHEYE", "fl_x": 3.0, "k1": 0.1, "w": 6, "h": 4,
               "frames": [{"file_path": "a.png", "transform_matrix": np.eye(4).tolist()}]}
    (tmp_path / "transforms.json").write_text(json.dumps(content))
    with pytest.raises(ValueError, match="camera_model 'OPENCV_FISHEYE' is not supported"):
        load_dataset(tmp_path, split="all")


def test_non_invertible_distortion_is_refused():
    K = torch.tensor([[90.0, 0.0, 81.0], [0.0, 92.0, 59.0], [0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="cannot be inverted"):
        undistorted_camera(K, 160, 120, Distortion(k1=-0.4))
