"""Checks of the numpy twins of the voxel-map kernels themselves (tests/map_reference.py).

- `reference_walk`: the ordered voxels a ray crosses, by dense sampling along the ray. Where two
  consecutive samples are not face neighbours the interval is bisected until they are, so no
  voxel clipped between samples is missed; a crossing of several faces at one point (an edge or
  corner, interval below 1e-9) is resolved with the project's tie rule: lowest axis first.
- `reference_bin`: the equi-angular cube-map direction bin.
"""

from __future__ import annotations

import numpy as np

from tests.map_reference import clip_to_grid, reference_bin, reference_walk
from vista.map import directions as dirs


def test_reference_walk_matches_analytic_crossings():
    """The dense-sampling twin against an event list of plane crossings for generic rays."""
    rng = np.random.default_rng(3)
    lower, size, dims = np.array([-1.0, 0.5, 0.0]), 0.25, (7, 5, 6)
    for _ in range(20):
        o = rng.uniform(lower, lower + np.array(dims) * size)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        walk = reference_walk(lower, size, dims, o, d)
        t_exit = clip_to_grid(lower, size, dims, o, d)[1]
        events = []
        for a in range(3):
            planes = lower[a] + np.arange(dims[a] + 1) * size
            ts = (planes - o[a]) / d[a]
            events += [(t, a) for t in ts if 0 < t < t_exit]
        events.sort()
        assert len(walk) == len(events) + 1
        for (voxel, t), (t_event, _) in zip(walk[1:], events):
            assert abs(t - t_event) < 1e-9


def test_bin_centers_fall_in_their_own_bins_and_bound_holds():
    for n in (1, 3, 4, 9):
        centers = dirs.bin_centers(n)
        assert centers.shape == (6 * n * n, 3)
        np.testing.assert_array_equal(reference_bin(centers, n), np.arange(6 * n * n))
        rng = np.random.default_rng(n)
        d = rng.normal(size=(20000, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        angle = np.arccos(np.clip((centers[reference_bin(d, n)] * d).sum(1), -1, 1))
        radius = dirs.covering_radius(n)
        assert angle.max() <= radius + 1e-9
        assert angle.max() > 0.8 * radius  # the radius is tight, not a loose over-estimate


