"""Hash-grid encoding: Warp kernels against the torch twin and against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from tests.helpers import all_devices
from vista.semantic.hashgrid import (
    HashGridEncoding,
    HashGridLayout,
    encode_hashgrid,
    encode_hashgrid_torch,
)

# Levels 0-2 dense, 3-5 hashed (T = 2^10 < 17^3), so both index paths are exercised.
LAYOUT = HashGridLayout.create(levels=6, features=3, log2_table_size=10, base_resolution=2, max_resolution=64)


def _points(count: int, seed: int, device: str, margin: float = 0.0) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return (torch.rand(count, 3, generator=generator) * (1 + 2 * margin) - margin).to(device)


def _table(layout: HashGridLayout, seed: int, device: str) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return torch.randn(layout.rows, layout.features, generator=generator).to(device)


def test_layout_follows_instant_ngp():
    assert LAYOUT.resolutions == (2, 4, 8, 16, 32, 64)  # growth factor b = 2 exactly
    assert LAYOUT.dense == (True, True, True, False, False, False)
    assert LAYOUT.sizes[:3] == (27, 125, 729) and LAYOUT.sizes[3:] == (1024,) * 3
    assert LAYOUT.offsets == tuple(int(x) for x in np.cumsum((0,) + LAYOUT.sizes[:-1]))
    assert LAYOUT.output_dim == 18
    odd = HashGridLayout.create(levels=5, features=2, log2_table_size=19, base_resolution=16, max_resolution=1000)
    growth = math.exp(math.log(1000 / 16) / 4)
    assert odd.resolutions == tuple(int(math.floor(16 * growth**level + 1e-6)) for level in range(5))


def test_layout_rejects_bad_values():
    with pytest.raises(ValueError, match="levels"):
        HashGridLayout.create(levels=0, features=2, log2_table_size=10, base_resolution=4, max_resolution=8)
    with pytest.raises(ValueError, match="max_resolution"):
        HashGridLayout.create(levels=2, features=2, log2_table_size=10, base_resolution=16, max_resolution=8)


def test_dense_level_is_trilinear_interpolation():
    """A one-level dense grid whose table holds a linear function reproduces it exactly."""
    layout = HashGridLayout.create(levels=1, features=1, log2_table_size=12, base_resolution=5, max_resolution=5)
    axis = torch.arange(6, dtype=torch.float32) / 5.0
    z, y, x = torch.meshgrid(axis, axis, axis, indexing="ij")  # row = ix + 6 (iy + 6 iz)
    table = (2.0 * x - 3.0 * y + 0.5 * z + 1.0).reshape(-1, 1)
    points = _points(200, 3, "cpu")
    expected = 2.0 * points[:, 0] - 3.0 * points[:, 1] + 0.5 * points[:, 2] + 1.0
    got = encode_hashgrid(points, table, layout)[:, 0]
    torch.testing.assert_close(got, expected, atol=1e-5, rtol=1e-5)


def test_hashed_rows_use_instant_ngp_primes():
    """A point on a vertex of a hashed level reads exactly the row the Instant-NGP hash names."""
    layout = HashGridLayout.create(levels=1, features=1, log2_table_size=6, base_resolution=8, max_resolution=8)
    assert not layout.dense[0]
    table = torch.arange(64, dtype=torch.float32)[:, None]
    vertices = torch.tensor([[1, 2, 3], [7, 0, 5], [8, 8, 8], [0, 0, 0]])
    expected = [((ix * 1) ^ ((iy * 2654435761) % 2**32) ^ ((iz * 805459861) % 2**32)) % 64 for ix, iy, iz in vertices.tolist()]
    got = encode_hashgrid(vertices.to(torch.float32) / 8.0, table, layout)[:, 0]
    assert got.tolist() == [float(e) for e in expected]


@all_devices
def test_forward_matches_torch_twin(device):
    points = _points(700, 0, device, margin=0.1)  # some outside the cube: clamped on both sides
    table = _table(LAYOUT, 1, device)
    got = encode_hashgrid(points, table, LAYOUT)
    expected = encode_hashgrid_torch(points, table, LAYOUT)
    assert got.shape == (700, LAYOUT.output_dim) and got.device == points.device
    torch.testing.assert_close(got, expected, atol=1e-5, rtol=1e-5)


@all_devices
def test_gradients_match_torch_twin(device):
    points = _points(500, 2, device, margin=0.05).requires_grad_(True)
    table = _table(LAYOUT, 3, device).requires_grad_(True)
    cotangent = torch.randn(500, LAYOUT.output_dim, generator=torch.Generator().manual_seed(4)).to(device)
    got = torch.autograd.grad((encode_hashgrid(points, table, LAYOUT) * cotangent).sum(), [points, table])
    expected = torch.autograd.grad((encode_hashgrid_torch(points, table, LAYOUT) * cotangent).sum(), [points, table])
    torch.testing.assert_close(got[1], expected[1], atol=1e-4, rtol=1e-4)  # table: atomic scatter
    torch.testing.assert_close(got[0], expected[0], atol=1e-3, rtol=1e-4)  # positions
    outside = ((points < 0) | (points > 1)).detach()
    assert bool(outside.any()) and bool((got[0][outside] == 0).all())  # clamped axes carry no gradient


def test_position_gradient_matches_finite_differences():
    """The kernel's d/dx against central differences (double precision twin, interior points)."""
    layout = HashGridLayout.create(levels=3, features=2, log2_table_size=8, base_resolution=3, max_resolution=12)
    points = _points(40, 5, "cpu") * 0.9 + 0.05
    table = _table(layout, 6, "cpu")
    cotangent = torch.randn(40, layout.output_dim, generator=torch.Generator().manual_seed(7))
    leaf = points.clone().requires_grad_(True)
    grad = torch.autograd.grad((encode_hashgrid(leaf, table, layout) * cotangent).sum(), [leaf])[0]
    step = 2e-4
    numeric = torch.zeros_like(points)
    for axis in range(3):
        offset = torch.zeros(3)
        offset[axis] = step
        plus = (encode_hashgrid(points + offset, table, layout) * cotangent).sum(dim=1)
        minus = (encode_hashgrid(points - offset, table, layout) * cotangent).sum(dim=1)
        numeric[:, axis] = (plus - minus) / (2 * step)
    # The encoding is piecewise trilinear: a few points may straddle a cell face within +-step.
    close = (grad - numeric).abs().amax(dim=1) < 2e-2 * (1 + numeric.abs().amax(dim=1))
    assert close.float().mean() >= 0.95


@all_devices
def test_module_trains_with_both_backends_identically(device):
    points = _points(300, 8, device)
    target = torch.sin(6 * points[:, :1]).repeat(1, LAYOUT.output_dim)
    results = []
    for backend in ("warp", "torch"):
        module = HashGridEncoding(LAYOUT, device=device, seed=11, backend=backend)
        optimizer = torch.optim.Adam(module.parameters(), lr=1e-2)
        for _ in range(5):
            loss = ((module(points) - target) ** 2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        results.append(module.table.detach())
    torch.testing.assert_close(results[0], results[1], atol=1e-4, rtol=1e-4)


def test_empty_input_and_bad_shapes():
    table = _table(LAYOUT, 0, "cpu").requires_grad_(True)
    empty = torch.zeros(0, 3, requires_grad=True)
    out = encode_hashgrid(empty, table, LAYOUT)
    assert out.shape == (0, LAYOUT.output_dim)
    out.sum().backward()
    assert bool((table.grad == 0).all())
    with pytest.raises(ValueError, match="positions"):
        encode_hashgrid(torch.zeros(4, 2), table, LAYOUT)
    with pytest.raises(ValueError, match="table"):
        encode_hashgrid(torch.zeros(4, 3), torch.zeros(5, 3), LAYOUT)
    with pytest.raises(ValueError, match="backend"):
        HashGridEncoding(LAYOUT, device="cpu", backend="cuda-only")


@all_devices
def test_non_finite_positions_stay_inside_the_table(device):
    table = _table(LAYOUT, 9, device)
    bad = torch.tensor([[float("nan"), 0.5, 0.5], [float("inf"), -float("inf"), 0.2]], device=device)
    clamped = torch.tensor([[0.0, 0.5, 0.5], [1.0, 0.0, 0.2]], device=device)
    torch.testing.assert_close(encode_hashgrid(bad, table, LAYOUT), encode_hashgrid(clamped, table, LAYOUT))
