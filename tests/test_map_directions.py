"""Bounded direction storage: the gain error against keeping every training direction.

Test scene: a unit sphere of points in a 3 m box of 0.1 m voxels, 12 training cameras on a ring
around it (32 x 24, 90 deg field of view) and 16 candidate cameras elsewhere on the sphere of
views. The reference keeps every training ray's direction in the voxel where it ended (numpy
lists; the authors' storage) and evaluates g exactly.

Measured (CPU, this scene, 1524 candidate rays that end in an occupied voxel with stored
directions): with the default K = 486 bins the mean |error| is 0.013 and the max 0.050, within
the analytic bound 0.067; K = 294: 0.017 / 0.073 (bound 0.085); K = 150: 0.023 / 0.098 (bound
0.117); K = 54: 0.039 / 0.146 (bound 0.184).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import all_devices
from tests.map_reference import reference_rays
from vista.cameras import Cameras
from vista.geometry import look_at
from vista.map.voxel_map import VoxelMap
from vista.score.gain import render_gains

K = np.array([[16.0, 0.0, 16.0], [0.0, 16.0, 12.0], [0.0, 0.0, 1.0]])


def _cameras(n, seed, ring):
    rng = np.random.default_rng(seed)
    if ring:
        az = np.linspace(0, 2 * np.pi, n, endpoint=False)
        el = np.full(n, 0.3)
    else:
        az, el = rng.uniform(0, 2 * np.pi, n), rng.uniform(-1.0, 1.0, n)
    radius = rng.uniform(2.6, 3.2, n)
    eyes = radius[:, None] * np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], 1)
    return look_at(eyes, rng.normal(scale=0.1, size=(n, 3))).numpy()


def _gain_errors(max_directions):
    rng = np.random.default_rng(0)
    points = rng.normal(size=(20000, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    vmap = VoxelMap([-1.5] * 3, [1.5] * 3, 0.1, device="cpu", max_directions=max_directions)
    vmap.integrate_points(points)
    train = _cameras(12, 1, ring=True)
    vmap.integrate_cameras(Cameras(K, train, 32, 24))
    classes = vmap.classes.numpy()
    dims = vmap.dims

    def first_stop(origins, dirs, stop_classes):
        # Walks from the (separately tested) traversal kernel; the stopping rule is applied here.
        voxels, _, counts = vmap.trace(origins, dirs)
        voxels = voxels.numpy()
        flat = classes.reshape(-1)
        out = np.full(len(origins), -1)
        for n in range(len(origins)):
            walk = voxels[n, : counts[n]]
            hits = np.flatnonzero(np.isin(flat[walk], stop_classes))
            if len(hits):
                out[n] = walk[hits[0]]
        return out

    o, d = reference_rays(K, train.astype(np.float32), 32, 24)
    ends = first_stop(o, d, [2])
    stored: dict[int, list] = {}
    for voxel, direction in zip(ends, d):
        if voxel >= 0:
            stored.setdefault(int(voxel), []).append(direction)
    cands = _cameras(16, 2, ring=False)
    out = render_gains(vmap, Cameras(K, cands, 32, 24)).gain.reshape(-1).numpy()
    o, d = reference_rays(K, cands.astype(np.float32), 32, 24)
    stops = first_stop(o, d, [0, 2])
    errors = []
    for n, voxel in enumerate(stops):
        if voxel < 0:
            assert out[n] == 0.0
        elif classes.reshape(-1)[voxel] == 0 or voxel not in stored:
            assert out[n] == 1.0
        else:
            exact = (1.0 - (np.array(stored[voxel]) @ d[n]).max()) / 2.0
            errors.append(abs(out[n] - exact))
    assert dims == (30, 30, 30) and len(errors) > 1000
    return np.array(errors), vmap.gain_error_bound


@pytest.mark.parametrize("max_directions, mean_limit", [(486, 0.015), (150, 0.026)])
def test_bounded_directions_gain_error(max_directions, mean_limit):
    errors, bound = _gain_errors(max_directions)
    assert errors.max() <= bound + 1e-5
    assert errors.mean() < mean_limit
    assert errors.mean() > 0.0  # binning is not exact: the comparison is real


@all_devices
def test_every_bit_position_is_stored_and_read(device):
    """One voxel seen along chosen bin centres (bit 0, 1, 17, 30, 31 of every mask word): the
    stored bins are exactly those, and candidate gains use every one of them."""
    vmap = VoxelMap([0.0] * 3, [1.0] * 3, 1.0, device=device)
    vmap.integrate_points([[0.5, 0.5, 0.5]])
    centers = vmap._bin_centers.cpu().numpy().astype(float)
    chosen = np.array([b for b in range(vmap.max_directions) if b % 32 in (0, 1, 17, 30, 31)])
    one = np.array([[100.0, 0.0, 0.5], [0.0, 100.0, 0.5], [0.0, 0.0, 1.0]])
    centre = np.full(3, 0.5)
    vmap.integrate_cameras(Cameras(one, look_at(centre - 5.0 * centers[chosen], np.tile(centre, (len(chosen), 1))), 1, 1))
    np.testing.assert_array_equal(np.flatnonzero(vmap.direction_masks()[0].cpu().numpy()), chosen)
    rng = np.random.default_rng(4)
    d = rng.normal(size=(300, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    gains = render_gains(vmap, Cameras(one, look_at(centre - 5.0 * d, np.tile(centre, (300, 1))), 1, 1)).gain.reshape(-1)
    expected = (1.0 - (d @ centers[chosen].T).max(1)) / 2.0
    np.testing.assert_allclose(gains.cpu().numpy(), expected, atol=2e-5)
