"""vista.cameras.Cameras and vista.geometry.intrinsics_from_fov: values against hand-computed
references, indexing, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from vista.cameras import Cameras
from vista.geometry import intrinsics_from_fov, look_at

K = np.array([[20.0, 0.0, 8.0], [0.0, 20.0, 6.0], [0.0, 0.0, 1.0]])


def _poses(n: int) -> torch.Tensor:
    eyes = np.stack([np.arange(n, dtype=np.float64) + 3.0, np.zeros(n), np.ones(n)], 1)
    return look_at(eyes, np.zeros((n, 3)))


def test_intrinsics_from_fov_is_the_centred_pinhole():
    K90 = intrinsics_from_fov(90.0, 64, 48)  # tan(45 deg) = 1: f = W / 2
    assert K90.dtype == torch.float32
    np.testing.assert_array_equal(K90.numpy(), [[32.0, 0.0, 32.0], [0.0, 32.0, 24.0], [0.0, 0.0, 1.0]])
    K60 = intrinsics_from_fov(60.0, 100, 50)
    assert float(K60[0, 0]) == pytest.approx(50.0 / math.tan(math.radians(30.0)), rel=1e-6)
    with pytest.raises(ValueError, match="fov_deg"):
        intrinsics_from_fov(180.0, 8, 6)
    with pytest.raises(ValueError, match="width"):
        intrinsics_from_fov(60.0, 0, 6)


def test_cameras_hold_float32_batches_and_index_keeping_the_batch_dimension():
    c2w = _poses(5)
    cams = Cameras(K, c2w, 16, 12)
    assert len(cams) == 5 and cams.size == (16, 12) and cams.K.dtype == cams.c2w.dtype == torch.float32
    torch.testing.assert_close(cams.c2w, c2w.float(), rtol=0, atol=0)
    one = Cameras(K, c2w[2], 16, 12)  # a single [4, 4] pose is a batch of one
    assert one.c2w.shape == (1, 4, 4) and torch.equal(one.c2w[0], cams.c2w[2])
    assert torch.equal(cams[2].c2w, one.c2w) and len(cams[1:4]) == 3 and len(cams[[0, 4]]) == 2
    assert len(cams[torch.tensor([True, False, True, False, False])]) == 2
    assert len(cams[[]]) == 0 and cams[[]].size == (16, 12)
    moved = cams.with_poses(c2w[:2])
    assert len(moved) == 2 and torch.equal(moved.K, cams.K)
    # w2c is the rigid inverse: w2c @ c2w = I, and it maps the eye to the origin.
    eye = torch.eye(4).expand(5, 4, 4)
    torch.testing.assert_close(cams.w2c @ cams.c2w, eye, atol=1e-5, rtol=0)
    origin = (cams.w2c @ torch.cat([cams.c2w[:, :3, 3], torch.ones(5, 1)], 1)[..., None])[..., 0]
    torch.testing.assert_close(origin[:, :3], torch.zeros(5, 3), atol=1e-5, rtol=0)
    assert cams.to("cpu").device.type == "cpu"


def test_cameras_reject_bad_input_naming_it():
    c2w = _poses(2)
    with pytest.raises(ValueError, match="K: expected shape"):
        Cameras(K[:2], c2w, 16, 12)
    with pytest.raises(ValueError, match="K: expected positive focal lengths"):
        Cameras(np.diag([0.0, 20.0, 1.0]), c2w, 16, 12)
    with pytest.raises(ValueError, match="K: contains NaN"):
        Cameras(np.full((3, 3), np.nan), c2w, 16, 12)
    with pytest.raises(ValueError, match=r"c2w: expected shape \[B, 4, 4\]"):
        Cameras(K, torch.zeros(2, 3, 4), 16, 12)
    bad = c2w.clone()
    bad[1, 0, 3] = float("inf")
    with pytest.raises(ValueError, match="c2w: contains NaN or infinite"):
        Cameras(K, bad, 16, 12)
    with pytest.raises(ValueError, match="width"):
        Cameras(K, c2w, 0, 12)
    with pytest.raises(ValueError, match="height"):
        Cameras(K, c2w, 16, 12.5)
    scaled = Cameras(K, c2w * 2.0, 16, 12)  # legal to hold, refused where rigid poses are required
    with pytest.raises(ValueError, match="orthonormal"):
        scaled.check_rigid()
    Cameras(K, c2w, 16, 12).check_rigid()
    Cameras(K, torch.zeros(0, 4, 4), 16, 12).check_rigid()  # an empty batch is rigid
