"""vista.online.ObservedRelevance: per-voxel sums of observed relevance on the VoxelMap's lattice,
against a brute-force binning, through a rolling grid's moves, and bad input; surface_relevance
against an all-pairs reference; the depth-edge halo (docs/explore.md item 8) on its synthetic
reproduction (benchmarks/observed_halo.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vista.map.voxel_map import VoxelMap
from vista.online.observations import ObservedRelevance, surface_relevance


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


def surface_reference(values: np.ndarray, depth: np.ndarray, radius: int, tolerance: float) -> np.ndarray:
    """surface_relevance by all pixel pairs: p's value is the mean over the pixels q with
    |row_q - row_p| <= radius, |col_q - col_p| <= radius, depth_q > 0 and
    |depth_q - depth_p| <= tolerance * depth_p; a pixel without depth keeps its value."""
    height, width = values.shape
    rows, cols = np.divmod(np.arange(height * width), width)
    z, v = depth.reshape(-1).astype(np.float64), values.reshape(-1).astype(np.float64)
    near = (np.abs(rows[:, None] - rows[None]) <= radius) & (np.abs(cols[:, None] - cols[None]) <= radius)
    same = near & (z[None] > 0) & (np.abs(z[None] - z[:, None]) <= tolerance * z[:, None])
    out = (same * v[None]).sum(1) / np.maximum(same.sum(1), 1)
    return np.where(z > 0, out, v).reshape(height, width)


@pytest.mark.parametrize("radius, tolerance", [(1, 0.05), (3, 0.05), (2, 0.5), (0, 0.1)])
def test_surface_relevance_is_the_all_pairs_surface_mean(radius, tolerance):
    rng = np.random.default_rng(1)
    depth = rng.choice([1.0, 1.03, 2.0, 3.5, 0.0], size=(11, 13)) * rng.uniform(0.99, 1.01, (11, 13))
    values = rng.uniform(0.0, 1.0, (11, 13))
    out = surface_relevance(torch.as_tensor(values), torch.as_tensor(depth), radius=radius, tolerance=tolerance)
    assert out.dtype == torch.float32 and tuple(out.shape) == (11, 13)
    np.testing.assert_allclose(out.numpy(), surface_reference(values, depth, radius, tolerance), rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="radius"):
        surface_relevance(values, depth, radius=-1, tolerance=tolerance)
    with pytest.raises(ValueError, match="tolerance"):
        surface_relevance(values, depth, radius=radius, tolerance=float("nan"))
    with pytest.raises(ValueError, match="depth"):
        surface_relevance(values, depth[:, :4], radius=radius, tolerance=tolerance)


def test_a_jamb_in_front_of_the_sofa_is_not_observed_as_the_sofa_and_the_ladder_still_is():
    """The halo reproduction (benchmarks/observed_halo.py, development seed 100): an initialisation
    turn in front of a door with the sofa 2 m behind it; the explore CPU default's camera and
    encoder through OnlineMapper.add_frame. With each pixel's own relevance (the old observation)
    the door wall's cells that it scores >= 0.65 pool to >= 0.8 (a confirmable wrong detection);
    on the pixel's surface they pool below 0.8, and a ladder seen from 3 m keeps >= 0.8."""
    from benchmarks import observed_halo as R
    from vista.labels import DEFAULT_LABELS

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        old, new = (R.episode_config(o) for o in (["map.observed_depth_tolerance=null"], []))
        scene = R.door_scene(100)
        frames = R.render(scene, R.turns(100)["turn A"])
        mapper, majority = R.observe(scene, frames, "find the sofa", old)
        door = R.door_wall_voxels(mapper.observations, majority)
        before = mapper.observations
        halo = door & (before.sums / before.counts.clamp(min=1e-12) >= 0.65)
        assert int(halo.sum()) >= 4 and R.pooled(before, halo) >= 0.8  # the reproduction reproduces
        encoders = (mapper.image_encoder, mapper.text_encoder)
        after = R.observe(scene, frames, "find the sofa", new, encoders)[0].observations
        assert R.pooled(after, halo) < 0.8
        sofa = (majority == DEFAULT_LABELS.by_name("sofa").id) & (after.counts > 0)
        assert int(sofa.sum()) >= 20 and R.pooled(after, sofa) > 0.95
        scene = R.ladder_scene(100)
        mapper, majority = R.observe(scene, R.render(scene, R.ladder_states(100, 3.0)), "find the ladder", new)
        ladder = (majority == DEFAULT_LABELS.by_name("ladder").id) & (mapper.observations.counts > 0)
        assert int(ladder.sum()) >= 20 and R.pooled(mapper.observations, ladder) >= 0.85
    finally:
        torch.set_num_threads(previous)
