"""vista.online.ObservedRelevance: per-voxel sums of observed relevance on the VoxelMap's lattice,
against a brute-force binning, through a rolling grid's moves, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vista.map.voxel_map import VoxelMap
from vista.online.observations import ObservedRelevance


def test_sums_and_counts_are_the_brute_force_binning_and_follow_the_rolling_grid():
    rng = np.random.default_rng(0)
    vmap = VoxelMap([-1.0, -1.0, 0.0], [1.0, 1.0, 1.0], 0.1, device="cpu")
    observed = ObservedRelevance([-3.05, -2.0, -0.5], [3.0, 2.0, 1.5], voxel_size=0.1, origin=vmap.lower, device="cpu")
    points = rng.uniform([-2.9, -1.9, -0.4], [2.9, 1.9, 1.4], (5000, 3))
    values = rng.uniform(0.0, 1.0, 5000)
    weights = (rng.uniform(size=5000) > 0.2).astype(np.float64)
    observed.add(points, values, weights)
    outside = np.array([[10.0, 0.0, 0.5], [0.0, 0.0, -3.0]])
    observed.add(outside, np.ones(2))
    assert observed.outside == 2
    for shift in ((0.0, 0.0, 0.0), (1.3, -0.7, 0.0)):  # the grid moves by whole voxels
        vmap.recenter(np.asarray(vmap.center) + np.asarray(shift))
        vmap.integrate_points(points[:2000])
        centres = vmap.voxel_centers().double().numpy()
        sums, counts = (t.numpy() for t in observed.lookup(centres))
        # Brute force: the VoxelMap's own voxel of every point, compared index by index.
        ijk = np.floor((points - np.asarray(vmap.lower)) / 0.1).astype(np.int64)
        occupied = vmap.occupied_indices().numpy()
        match = (occupied[:, None, :] == ijk[None]).all(-1)
        np.testing.assert_allclose(counts, match @ weights)
        np.testing.assert_allclose(sums, match @ (weights * values), rtol=1e-6)  # values travel as float32
        assert counts.sum() > 0
    sums, counts = observed.lookup(np.array([[20.0, 0.0, 0.5]]))  # outside the box: nothing observed
    assert float(sums[0]) == 0.0 and float(counts[0]) == 0.0


def test_bad_input_names_it():
    with pytest.raises(ValueError, match="voxel_size"):
        ObservedRelevance([0, 0, 0], [1, 1, 1], voxel_size=0.0, origin=[0, 0, 0], device="cpu")
    with pytest.raises(ValueError, match="lower, upper"):
        ObservedRelevance([0, 0, 0], [1, 0, 1], voxel_size=0.1, origin=[0, 0, 0], device="cpu")
    observed = ObservedRelevance([0, 0, 0], [1, 1, 1], voxel_size=0.1, origin=[0, 0, 0], device="cpu")
    with pytest.raises(ValueError, match="points"):
        observed.add(torch.zeros(4, 2), torch.zeros(4))
    with pytest.raises(ValueError, match="values"):
        observed.add(torch.zeros(4, 3), torch.zeros(3))
    with pytest.raises(ValueError, match="weights"):
        observed.add(torch.zeros(4, 3), torch.zeros(4), -torch.ones(4))
