"""flatten and frontiers: hand-built priority cases, a numpy twin, brute-force frontiers and clusters."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from tests.helpers import all_devices
from tests.plan_helpers import F, O, U, hand_built_map
from vista.plan import BlindSpot, band_voxels, flatten, footprint_mask, frontiers


def flatten_twin(classes, relevance, k0, k1, radius_cells, known=None, blind=None, voxel=0.1, lower=(0, 0, 0)):
    """Numpy reference of vista_kernels.plan.flatten_columns (independent, shift-based)."""
    classes = np.asarray(classes)
    nx, ny, nz = classes.shape
    band = classes[:, :, k0:k1]
    unobserved = band == U
    if blind is not None:
        (bx, by), height, down, up = blind
        ci = lower[0] + (np.arange(nx) + 0.5) * voxel - bx
        cj = lower[1] + (np.arange(ny) + 0.5) * voxel - by
        d = np.sqrt(ci[:, None] ** 2 + cj[None, :] ** 2)[:, :, None]
        z = lower[2] + (np.arange(k0, k1) + 0.5) * voxel
        hidden = np.zeros(unobserved.shape, dtype=bool)
        if down > 0:
            hidden |= z[None, None, :] < height - d * down
        if up > 0:
            hidden |= z[None, None, :] > height + d * up
        unobserved &= ~hidden
    col = np.full((nx, ny), F, dtype=np.int8)
    col[unobserved.any(-1)] = U
    if known is not None:
        col[known & (col == U)] = F
    col[(band == O).any(-1)] = O
    semantic = np.asarray(relevance)[:, :, k0:k1].sum(-1)
    reach = int(math.ceil(radius_cells + 0.5))
    pad = reach + 1
    padded = np.pad(col, pad, constant_values=-1)  # -1: outside the grid
    pess = col == F
    opt = col != O
    for di in range(-reach, reach + 1):
        for dj in range(-reach, reach + 1):
            ex, ey = max(abs(di) - 0.5, 0.0), max(abs(dj) - 0.5, 0.0)
            if ex * ex + ey * ey > radius_cells**2:
                continue
            shifted = padded[pad + di:pad + di + nx, pad + dj:pad + dj + ny]
            pess &= shifted == F
            opt &= shifted != O
    return col, semantic, pess, opt


def test_flatten_priority_on_a_hand_built_grid():
    # 6 x 1 columns, 5 voxels high, band = voxels 1..3 (voxel 0 floor, voxel 4 ceiling).
    columns = [
        [O, F, F, F, O],  # floor and ceiling occupied, band free -> free
        [F, F, O, F, F],  # one occupied band voxel -> occupied
        [F, U, F, F, F],  # unobserved beats free
        [F, U, O, U, F],  # occupied beats unobserved
        [U, F, F, F, U],  # unobserved outside the band does not count
        [F, F, F, U, F],
    ]
    classes = np.array(columns, dtype=np.int8)[:, None, :]
    relevance = np.zeros(classes.shape, dtype=np.float32)
    relevance[1, 0, 2] = 0.7
    relevance[3, 0, 2] = 0.4
    relevance[0, 0, 0] = 5.0  # floor voxel: outside the band, not summed
    relevance[0, 0, 4] = 3.0
    vmap = hand_built_map(classes, relevance=relevance)
    top = flatten(vmap, (0.1, 0.4), robot_radius=0.01)
    assert band_voxels(vmap, (0.1, 0.4)) == (1, 4)
    assert top.z_band == pytest.approx((0.1, 0.4))
    np.testing.assert_array_equal(top.classes[:, 0], [F, O, U, O, F, U])
    np.testing.assert_allclose(top.semantic[:, 0], [0, 0.7, 0, 0.4, 0, 0], atol=1e-7)
    # Radius 0.01 blocks only the cell itself; the grid's outside is unobserved for the
    # pessimistic mask but the cell's own square is all that lies within 0.01 m.
    np.testing.assert_array_equal(top.traversable[:, 0], [True, False, False, False, True, False])
    np.testing.assert_array_equal(top.traversable_optimistic[:, 0], [True, False, True, False, True, True])


@all_devices
@pytest.mark.parametrize("radius", [0.05, 0.17, 0.25])
def test_flatten_matches_numpy_twin(device, radius):
    rng = np.random.default_rng(int(radius * 100))
    classes = rng.choice([U, F, O], size=(24, 20, 7), p=[0.003, 0.994, 0.003]).astype(np.int8)
    classes[:, :, 0] = O  # a floor, left out by the band
    classes[2:9, 2:8, 1:3] = U  # unobserved patches under and over the blind cones, under the visited points
    classes[4:10, 3:8, 4:6] = U
    relevance = np.where(classes == O, rng.random(classes.shape), 0.0).astype(np.float32)
    vmap = hand_built_map(classes, relevance=relevance, device=device)
    visited = np.array([[0.33, 0.41], [0.9, 0.75]])
    known = footprint_mask((24, 20), (0, 0), 0.1, visited, radius)
    blind = BlindSpot((0.6, 0.5), 0.35, 0.9, 1.3)
    for kwargs, twin_args in (({}, {}), ({"visited_xy": visited, "blind_spot": blind},
                                          {"known": known, "blind": ((0.6, 0.5), 0.35, 0.9, 1.3)})):
        top = flatten(vmap, (0.1, 0.6), robot_radius=radius, **kwargs)
        col, semantic, pess, opt = flatten_twin(classes, relevance, 1, 6, radius / 0.1, **twin_args)
        np.testing.assert_array_equal(top.classes, col)
        np.testing.assert_allclose(top.semantic, semantic, rtol=1e-6, atol=1e-6)
        np.testing.assert_array_equal(top.traversable, pess)
        np.testing.assert_array_equal(top.traversable_optimistic, opt)
        assert top.traversable.any() and not top.traversable.all()
    assert top.known_free > 0


def test_footprint_mask_brute_force():
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.2, 1.3, (9, 2))
    # Repeated points (a long path) and points outside the grid too.
    many = np.concatenate([xy, xy[::-1], xy[:4] + 0.002, [[-3.0, 0.5], [0.5, 9.0]]])
    for points in (xy, many):
        mask = footprint_mask((10, 12), (0.0, 0.1), 0.1, points, 0.23)
        expected = np.zeros((10, 12), dtype=bool)
        for i in range(10):
            for j in range(12):
                centre = np.array([(i + 0.5) * 0.1, 0.1 + (j + 0.5) * 0.1])
                expected[i, j] = (np.linalg.norm(points - centre, axis=1) <= 0.23).any()
        np.testing.assert_array_equal(mask, expected)


def test_blind_spot_clears_only_inside_the_cones():
    # One row of columns at distance 0.05 .. 0.95 m from the camera at x = 0, band voxels 1..8.
    classes = np.full((10, 1, 10), F, dtype=np.int8)
    classes[:, 0, 1] = U  # z = 0.15: unobserved everywhere at the bottom of the band
    classes[7, 0, 4] = U  # z = 0.45 in column 7 (d = 0.75): between the cones there
    classes[:, 0, 8] = U  # z = 0.85: over the camera
    vmap = hand_built_map(classes)
    # Camera at 0.6 m, lowest ray 45 degrees down (visible from z = 0.6 - d), highest ray
    # tan = 0.5 up (visible to z = 0.6 + d / 2).
    top = flatten(vmap, (0.1, 0.9), robot_radius=0.01, blind_spot=BlindSpot((0.0, 0.05), 0.6, 1.0, 0.5))
    d = (np.arange(10) + 0.5) * 0.1
    expected = np.where((0.15 < 0.6 - d) & (0.85 > 0.6 + 0.5 * d), F, U)
    expected[7] = U
    assert 0 < (expected == F).sum() < 10
    np.testing.assert_array_equal(top.classes[:, 0], expected)
    assert top.known_free == int((expected == F).sum())
    assert BlindSpot((0.0, 0.0), 1.0, 1.0).radius(0.2) == pytest.approx(0.8)
    spot = BlindSpot.of_camera((0, 0), 1.0, 0.0, 90.0, 64, 64)  # square 90 degree camera: 45 degrees either way
    assert spot.down == pytest.approx(1.0) and spot.up == pytest.approx(1.0)
    tipped = BlindSpot.of_camera((0, 0), 1.0, 0.5, 90.0, 64, 64)
    assert tipped.down == pytest.approx(np.tan(np.pi / 4 + 0.5)) and tipped.up == pytest.approx(np.tan(np.pi / 4 - 0.5))


def _brute_frontiers(classes):
    nx, ny = classes.shape
    out = np.zeros((nx, ny), dtype=bool)
    for i in range(nx):
        for j in range(ny):
            if classes[i, j] != F:
                continue
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                a, b = i + di, j + dj
                if not (0 <= a < nx and 0 <= b < ny) or classes[a, b] == U:
                    out[i, j] = True
    return out


def _flood_clusters(mask):
    """Clusters of an 8-connected flood fill, in C order of their first cell."""
    seen = np.zeros_like(mask)
    clusters = []
    for i, j in zip(*np.nonzero(mask)):
        if seen[i, j]:
            continue
        queue, cells = deque([(i, j)]), []
        seen[i, j] = True
        while queue:
            a, b = queue.popleft()
            cells.append((a, b))
            for da in (-1, 0, 1):
                for db in (-1, 0, 1):
                    c, d = a + da, b + db
                    if 0 <= c < mask.shape[0] and 0 <= d < mask.shape[1] and mask[c, d] and not seen[c, d]:
                        seen[c, d] = True
                        queue.append((c, d))
        clusters.append(np.array(cells))
    return clusters


@all_devices
def test_frontiers_match_brute_force(device):
    rng = np.random.default_rng(7)
    classes = np.ones((23, 17, 3), dtype=np.int8)
    classes[:, :, 1] = rng.choice([U, F, O], size=(23, 17), p=[0.3, 0.6, 0.1])
    vmap = hand_built_map(classes, device=device)
    top = flatten(vmap, (0.1, 0.2), robot_radius=0.05)
    for minimum in (1, 3):
        front = frontiers(top, min_cluster_size=minimum)
        expected = _brute_frontiers(top.classes)
        np.testing.assert_array_equal(front.mask, expected)
        clusters = _flood_clusters(expected)
        kept = [c for c in clusters if len(c) >= minimum]
        assert front.num_clusters == len(kept)
        assert front.dropped_clusters == len(clusters) - len(kept)
        assert front.dropped_cells == sum(len(c) for c in clusters if len(c) < minimum)
        np.testing.assert_array_equal(front.cluster_sizes, [len(c) for c in kept])
        centroids = np.array([top.centres_of(c).mean(0) for c in kept])
        np.testing.assert_allclose(front.cluster_centroids, centroids, atol=1e-12)
        assert front.count == sum(len(c) for c in kept)
        np.testing.assert_allclose(front.xy, top.centres_of(front.cells))
        for label, cells in enumerate(kept):
            got = {tuple(c) for c in front.cells[front.labels == label]}
            assert got == {tuple(c) for c in cells}
    assert frontiers(top, 1).dropped_clusters == 0


def test_bad_z_band_and_radius():
    vmap = hand_built_map(np.ones((4, 4, 5), dtype=np.int8))
    with pytest.raises(ValueError, match="z_band.*outside the grid"):
        flatten(vmap, (0.1, 0.9), robot_radius=0.1)
    with pytest.raises(ValueError, match="z_band.*outside the grid"):
        flatten(vmap, (-0.5, 0.3), robot_radius=0.1)
    with pytest.raises(ValueError, match="z_band: expected z_low < z_high"):
        flatten(vmap, (0.3, 0.1), robot_radius=0.1)
    with pytest.raises(ValueError, match="z_band.*no voxel centre"):
        flatten(vmap, (0.16, 0.18), robot_radius=0.1)
    with pytest.raises(ValueError, match="z_band"):
        flatten(vmap, (float("nan"), 0.3), robot_radius=0.1)
    with pytest.raises(ValueError, match="robot_radius"):
        flatten(vmap, (0.1, 0.3), robot_radius=0.0)
    with pytest.raises(ValueError, match="min_cluster_size"):
        frontiers(flatten(vmap, (0.1, 0.3), robot_radius=0.1), min_cluster_size=0)
