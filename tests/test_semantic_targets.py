"""Distillation targets kernel (vista_kernels/semantic_targets.py) against its torch twin and
closed forms: lift by depth, bounds test, bilinear lookup at pixel centres, invalid weights."""

from __future__ import annotations

import pytest
import torch

from tests.helpers import all_devices
from vista.semantic import field as field_module
from vista.semantic.field import distillation_targets, distillation_targets_torch

LOWER = torch.tensor([-0.7, -0.2, 1.0])
UPPER = torch.tensor([0.7, 1.3, 1.8])


def _camera(height: int, width: int, generator: torch.Generator):
    """A tilted camera near the box and intrinsics with an off-centre principal point."""
    from vista.geometry import look_at

    K = torch.tensor([[0.9 * width, 0.0, 0.45 * width], [0.0, 0.8 * width, 0.55 * height], [0.0, 0.0, 1.0]])
    eye = torch.tensor([0.1, -1.2, 1.0]) + 0.1 * torch.randn(3, generator=generator)
    return K, look_at(eye, torch.tensor([0.0, 0.0, 1.2]))


def _depth(height: int, width: int, generator: torch.Generator) -> torch.Tensor:
    """Depths from 0.3 to 3 m (many lifted points leave the box) with holes of every kind."""
    depth = 0.3 + 2.7 * torch.rand(height, width, generator=generator)
    depth[0, 0] = 0.0
    depth[-1, -1] = float("nan")
    depth[0, -1] = float("inf")
    depth[-1, 0] = -1.0
    holes = torch.rand(height, width, generator=generator) < 0.1
    depth[holes] = 0.0
    return depth


def _pixels(height: int, width: int, extra: int, generator: torch.Generator) -> torch.Tensor:
    """Every border pixel (corners included) plus `extra` random ones, flat int32 indices."""
    index = torch.arange(height * width).view(height, width)
    border = torch.cat([index[0], index[-1], index[:, 0], index[:, -1]])
    random = torch.randint(0, height * width, (extra,), generator=generator)
    return torch.cat([border, random]).to(torch.int32)


def _box_margin(points: torch.Tensor) -> torch.Tensor:
    """Distance of each point to the nearest face of the box (0 on a face), [R]."""
    return torch.minimum((points - LOWER.to(points.device)).abs(), (UPPER.to(points.device) - points).abs()).amin(dim=1)


@all_devices
@pytest.mark.parametrize(
    ("height", "width", "cells_h", "cells_w", "channels"),
    [(12, 16, 3, 4, 5), (9, 20, 4, 7, 16), (15, 11, 1, 6, 3), (8, 13, 5, 1, 33), (10, 10, 10, 10, 1)],
)
def test_kernel_matches_torch_twin(device, height, width, cells_h, cells_w, channels):
    generator = torch.Generator().manual_seed(height * 100 + width + channels)
    K, c2w = _camera(height, width, generator)
    depth = _depth(height, width, generator)
    features = torch.randn(cells_h, cells_w, channels, generator=generator)
    pixels = _pixels(height, width, 200, generator)
    on = [t.to(device) for t in (depth, pixels, features)]
    lower, upper = LOWER.to(device), UPPER.to(device)
    points, targets, weights = distillation_targets(*on, K, c2w, lower, upper)
    twin = distillation_targets_torch(*on, K.to(device), c2w.to(device), lower, upper)
    torch.testing.assert_close(points, twin[0], atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(targets, twin[1], atol=1e-5, rtol=1e-5)
    assert targets.shape == (pixels.shape[0], channels) and targets.is_contiguous()
    # The bounds test may differ only for points within float rounding of a face.
    differ = weights != twin[2]
    assert bool((_box_margin(twin[0])[differ] < 1e-5).all())
    z = depth.reshape(-1)[pixels.long()].to(device)
    invalid_depth = ~(torch.isfinite(z) & (z > 0))
    assert bool((weights[invalid_depth] == 0).all())
    assert int(weights.sum()) > 0
    lifted = twin[0][~invalid_depth]
    for axis in range(3):  # samples leave the box through each of its six faces
        assert bool((lifted[:, axis] < lower[axis]).any()) and bool((lifted[:, axis] > upper[axis]).any())
    # Invalid depth lifts to the camera centre.
    torch.testing.assert_close(points[invalid_depth], c2w[:3, 3].to(device).expand(int(invalid_depth.sum()), 3))


@all_devices
def test_targets_reproduce_a_linear_feature_grid(device):
    """Bilinear interpolation reproduces features linear in the cell indices between the outer
    cell centres and extends the edge values beyond them (closed form, no twin)."""
    height, width, cells_h, cells_w = 10, 14, 4, 6
    a = torch.arange(cells_h, dtype=torch.float32)[:, None, None]
    b = torch.arange(cells_w, dtype=torch.float32)[None, :, None]
    slopes = torch.tensor([[1.0, 0.0, 2.0], [0.0, 1.0, -3.0]])
    features = a * slopes[0] + b * slopes[1]  # [h, w, 3]
    pixels = torch.arange(height * width, dtype=torch.int32)
    depth = torch.ones(height, width)
    K, c2w = torch.tensor([[10.0, 0.0, 7.0], [0.0, 10.0, 5.0], [0.0, 0.0, 1.0]]), torch.eye(4)
    _, targets, _ = distillation_targets(
        depth.to(device), pixels.to(device), features.to(device), K, c2w, LOWER.to(device), UPPER.to(device)
    )
    rows, cols = pixels.long() // width, pixels.long() % width
    v = ((rows + 0.5) * cells_h / height - 0.5).clamp(0, cells_h - 1)
    u = ((cols + 0.5) * cells_w / width - 0.5).clamp(0, cells_w - 1)
    expected = v[:, None] * slopes[0] + u[:, None] * slopes[1]
    torch.testing.assert_close(targets.cpu(), expected, atol=1e-5, rtol=1e-5)


@all_devices
def test_lifted_points_project_back_to_their_pixel_centres(device):
    from vista.geometry import invert_rigid, project_points

    generator = torch.Generator().manual_seed(4)
    height, width = 9, 13
    K, c2w = _camera(height, width, generator)
    depth = 0.5 + torch.rand(height, width, generator=generator)
    pixels = _pixels(height, width, 20, generator)
    points, _, _ = distillation_targets(
        depth.to(device), pixels.to(device), torch.zeros(2, 2, 1, device=device), K, c2w,
        LOWER.to(device), UPPER.to(device),
    )
    image, z = project_points(K, invert_rigid(c2w), points.cpu())
    rows, cols = pixels.long() // width, pixels.long() % width
    torch.testing.assert_close(z, depth[rows, cols], atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(image, torch.stack([cols + 0.5, rows + 0.5], dim=1).float(), atol=1e-4, rtol=1e-5)


@all_devices
def test_channel_chunks_give_the_same_targets(device, monkeypatch):
    """The GPU's one-thread-per-channel split (and any other) equals one thread per sample."""
    generator = torch.Generator().manual_seed(5)
    height, width = 8, 12
    K, c2w = _camera(height, width, generator)
    inputs = [_depth(height, width, generator), _pixels(height, width, 30, generator),
              torch.randn(3, 5, 7, generator=generator)]
    inputs = [t.to(device) for t in inputs]
    box = (LOWER.to(device), UPPER.to(device))
    results = []
    for per_thread in (None, 1, 3, 7):
        monkeypatch.setitem(field_module.CHANNELS_PER_THREAD, torch.device(device).type, per_thread)
        results.append(distillation_targets(*inputs, K, c2w, *box))
    for result in results[1:]:
        for got, expected in zip(result, results[0]):
            assert torch.equal(got, expected)


def test_out_of_range_pixels_read_nothing_and_weigh_zero():
    features = torch.randn(2, 3, 4)
    pixels = torch.tensor([-1, 0, 6 * 5, 2**30], dtype=torch.int32)
    points, targets, weights = distillation_targets(
        torch.full((5, 6), 1.5), pixels, features, torch.tensor([[5.0, 0, 3], [0, 5.0, 2.5], [0, 0, 1]]), torch.eye(4),
        torch.full((3,), -10.0), torch.full((3,), 10.0),
    )
    outside = torch.tensor([True, False, True, True])
    assert weights.tolist() == [0.0, 1.0, 0.0, 0.0]
    assert bool((targets[outside] == 0).all()) and bool((points[outside] == 0).all())


def test_writes_into_given_outputs_and_checks_inputs():
    depth, features = torch.ones(4, 5), torch.randn(2, 2, 3)
    pixels = torch.arange(6, dtype=torch.int64)
    K, c2w = torch.tensor([[4.0, 0, 2.5], [0, 4.0, 2], [0, 0, 1]]), torch.eye(4)
    lower, upper = -torch.ones(3), torch.ones(3)
    buffers = torch.zeros(10, 3), torch.zeros(10, 3), torch.zeros(10)
    out = (buffers[0][2:8], buffers[1][2:8], buffers[2][2:8])
    returned = distillation_targets(depth, pixels, features, K, c2w, lower, upper, out=out)
    assert all(r.data_ptr() == o.data_ptr() for r, o in zip(returned, out))
    twin = distillation_targets_torch(depth, pixels, features, K, c2w, lower, upper)
    for written, expected in zip(out, twin):
        torch.testing.assert_close(written, expected)
    assert bool((buffers[1][:2] == 0).all()) and bool((buffers[1][8:] == 0).all())  # nothing outside the span
    with pytest.raises(ValueError, match="features"):
        distillation_targets(depth, pixels, features[0], K, c2w, lower, upper)
    with pytest.raises(ValueError, match="float32"):
        distillation_targets(depth.double(), pixels, features, K, c2w, lower, upper)
    with pytest.raises(ValueError, match="pixels"):
        distillation_targets(depth, pixels.float(), features, K, c2w, lower, upper)
    with pytest.raises(ValueError, match="non-empty"):
        distillation_targets(depth, pixels, torch.zeros(0, 2, 3), K, c2w, lower, upper)
    with pytest.raises(ValueError, match="out targets"):
        distillation_targets(depth, pixels, features, K, c2w, lower, upper, out=(out[0], torch.zeros(6, 4), out[2]))
    with pytest.raises(ValueError, match="c2w"):
        distillation_targets(depth, pixels, features, K, torch.eye(3), lower, upper)
