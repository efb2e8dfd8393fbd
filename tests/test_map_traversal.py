"""Amanatides-Woo traversal (vista_kernels/voxel.py) against the dense-sampling numpy twin."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import all_devices
from tests.map_reference import reference_walk
from vista.map.voxel_map import VoxelMap

LOWER = np.array([-1.0, 0.5, 0.0])
SIZE = 0.25
DIMS = (7, 5, 6)


def _map(device, lower=LOWER, size=SIZE, dims=DIMS):
    lower = np.asarray(lower, float)
    return VoxelMap(lower, lower + np.asarray(dims) * size, size, device=device)


def _compare(vmap, origins, directions, far=None):
    directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    voxels, entries, counts = vmap.trace(origins, directions, far=far)
    voxels, entries, counts = voxels.cpu().numpy(), entries.cpu().numpy(), counts.cpu().numpy()
    nx, ny, nz = vmap.dims
    for n, (o, d) in enumerate(zip(origins, directions)):
        # The kernel walks the float32 ray; the twin walks the same float32 values in float64.
        o32, d32 = o.astype(np.float32).astype(float), d.astype(np.float32).astype(float)
        walk = reference_walk(vmap.lower, vmap.voxel_size, vmap.dims, o32, d32, far=np.inf if far is None else far)
        expected = [(i * ny + j) * nz + k for (i, j, k), _ in walk]
        assert counts[n] == len(expected), f"ray {n}: {counts[n]} voxels, expected {len(expected)}"
        np.testing.assert_array_equal(voxels[n, : counts[n]], expected, err_msg=f"ray {n}")
        np.testing.assert_allclose(entries[n, : counts[n]], [t for _, t in walk], atol=2e-5, err_msg=f"ray {n}")
    return counts


@all_devices
def test_random_rays_inside_and_outside(device):
    rng = np.random.default_rng(0)
    vmap = _map(device)
    hi = LOWER + np.array(DIMS) * SIZE
    inside = rng.uniform(LOWER, hi, size=(60, 3))
    d_inside = rng.normal(size=(60, 3))
    # Rays from outside the box aimed at random points inside it.
    outside = rng.uniform(LOWER - 2.0, hi + 2.0, size=(60, 3))
    outside[:, 0] = np.where(rng.random(60) < 0.5, LOWER[0] - 1.5, hi[0] + 1.5)
    d_outside = rng.uniform(LOWER, hi, size=(60, 3)) - outside
    counts = _compare(vmap, np.concatenate([inside, outside]), np.concatenate([d_inside, d_outside]))
    assert (counts > 0).all()
    assert counts.max() > 10


@all_devices
def test_axis_parallel_rays(device):
    rng = np.random.default_rng(1)
    vmap = _map(device)
    hi = LOWER + np.array(DIMS) * SIZE
    origins, directions, crossing = [], [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            for start_outside in (False, True):
                o = rng.uniform(LOWER, hi)
                if start_outside:
                    o[axis] = (LOWER[axis] - 0.3) if sign > 0 else (hi[axis] + 0.3)
                d = np.zeros(3)
                d[axis] = sign
                origins.append(o)
                directions.append(d)
                crossing.append(DIMS[axis] if start_outside else -1)
    counts = _compare(vmap, np.array(origins), np.array(directions))
    # From outside, an axis-parallel walk visits every voxel of its row.
    crossing = np.array(crossing)
    np.testing.assert_array_equal(counts[crossing > 0], crossing[crossing > 0])


@all_devices
def test_rays_through_voxel_corners_follow_the_tie_rule(device):
    vmap = _map(device, lower=(0.0, 0.0, 0.0), size=0.5, dims=(6, 6, 6))
    centre = np.array([0.75, 0.75, 0.75])  # centre of voxel (1, 1, 1)
    directions = np.array([[1, 1, 0], [1, -1, 0], [-1, 0, -1], [0, 1, 1], [1, 1, 1], [-1, 1, -1], [1, 1, 1]], float)
    origins = np.array([centre] * 6 + [[-0.25, -0.25, -0.25]])  # the last enters through the grid corner
    counts = _compare(vmap, origins, directions)
    voxels, _, _ = vmap.trace(origins[4:5], directions[4:5] / np.sqrt(3))
    # Diagonal through corners: x steps first, then y, then z, at every corner.
    ijk = [np.unravel_index(v, (6, 6, 6)) for v in voxels[0, : counts[4]].tolist()]
    assert [tuple(map(int, v)) for v in ijk[:4]] == [(1, 1, 1), (2, 1, 1), (2, 2, 1), (2, 2, 2)]


@all_devices
def test_far_and_misses(device):
    vmap = _map(device)
    origins = np.array([[-3.0, 1.0, 0.7], [-3.0, 1.0, 0.7], [-3.0, 5.0, 0.7], [-0.9, 0.6, 0.1]])
    directions = np.array([[1.0, 0.01, 0.02], [1.0, 0.01, 0.02], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    counts = _compare(vmap, origins, directions)
    assert counts[2] == 0  # passes beside the grid
    assert counts[3] == 1  # starts inside, leaves at once
    near = _compare(vmap, origins[:1], directions[:1], far=2.6)
    assert 0 < near[0] < counts[0]
    assert _compare(vmap, origins[:1], directions[:1], far=1.5)[0] == 0  # grid starts beyond far


def test_trace_rejects_zero_directions():
    vmap = _map("cpu")
    with pytest.raises(ValueError, match="directions"):
        vmap.trace(np.zeros((1, 3)), np.zeros((1, 3)))
