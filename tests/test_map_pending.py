"""PendingViews (batch-aware gain) and unobserved_coverage against numpy brute force."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.helpers import all_devices
from tests.map_helpers import HOLE_K, K_SMALL, hole_candidates, hole_map, ring_candidates, voxel_scene
from tests.map_reference import BruteForce
from vista.cameras import Cameras
from vista.map.coverage import unobserved_coverage
from vista.score.gain import image_gains, render_gains
from vista.score.pending import PendingViews


@all_devices
def test_pending_gain_matches_brute_force(device):
    vmap, *_, c2w = voxel_scene(device)
    vmap.integrate_cameras(Cameras(K_SMALL, c2w, 8, 6))
    cands = ring_candidates(5, 11)
    brute = BruteForce(vmap)
    stops = [brute.stops(K_SMALL, cands[b : b + 1], 8, 6) for b in range(5)]
    pending = PendingViews(vmap)
    # Empty pending views are the paper's gain, bit for bit.
    assert torch.equal(render_gains(vmap, Cameras(K_SMALL, cands, 8, 6), pending=pending).gain, render_gains(vmap, Cameras(K_SMALL, cands, 8, 6)).gain)
    for pick in (3, 0):
        pending.add(Cameras(K_SMALL, cands[pick : pick + 1], 8, 6))
        brute.add(stops[pick])
        got = render_gains(vmap, Cameras(K_SMALL, cands, 8, 6), pending=pending).gain.reshape(5, -1).cpu().numpy()
        expected = np.stack([brute.gains(s) for s in stops])
        np.testing.assert_allclose(got, expected, atol=1e-5)
        means, _ = image_gains(vmap, Cameras(K_SMALL, cands, 8, 6), pending=pending)
        np.testing.assert_allclose(means.cpu().numpy(), expected.mean(1), atol=1e-5)
    # The picks lowered the gain of what they saw, unobserved voxels included.
    assert got[3].max() < 0.1 and got.mean() < render_gains(vmap, Cameras(K_SMALL, cands, 8, 6)).gain.mean().item()
    assert any(brute.classes[v] == 0 for v in brute.pending)
    # Pending storage equals the brute-force sets, voxel by voxel.
    nx, ny, nz = vmap.dims
    lin = pending.voxels().cpu().numpy()
    masks = pending.direction_masks().cpu().numpy()
    as_ijk = [(int(v // (ny * nz)), int(v // nz % ny), int(v % nz)) for v in lin]
    assert {v: set(np.flatnonzero(masks[n]).tolist()) for n, v in enumerate(as_ijk)} == brute.pending
    assert pending.num_views == 2 and pending.num_voxels == len(brute.pending)


def test_pending_views_refuse_a_changed_or_foreign_map():
    vmap, *_, c2w = voxel_scene("cpu")
    pending = PendingViews(vmap, capacity=1)
    pending.add(Cameras(K_SMALL, c2w[:1], 8, 6))  # grows past capacity 1
    assert pending.num_voxels > 1
    other, *_ = voxel_scene("cpu")
    with pytest.raises(ValueError, match="another VoxelMap"):
        image_gains(other, Cameras(K_SMALL, c2w, 8, 6), pending=pending)
    vmap.integrate_cameras(Cameras(K_SMALL, c2w, 8, 6))
    with pytest.raises(ValueError, match="changed"):
        image_gains(vmap, Cameras(K_SMALL, c2w, 8, 6), pending=pending)
    with pytest.raises(ValueError, match="vmap"):
        PendingViews("not a map")


@all_devices
def test_unobserved_coverage_matches_brute_force(device):
    vmap, *_, c2w = voxel_scene(device)
    vmap.integrate_cameras(Cameras(K_SMALL, c2w, 8, 6))
    brute = BruteForce(vmap)
    test, picks = ring_candidates(3, 21), ring_candidates(2, 22)
    test_stops = brute.stops(K_SMALL, test, 8, 6)
    reached = {stop[0] for stop, _ in brute.stops(K_SMALL, picks, 8, 6) if stop is not None}
    unobserved = [stop[0] for stop, _ in test_stops if stop is not None and brute.classes[stop[0]] == 0]
    K = torch.as_tensor(K_SMALL, dtype=torch.float32)
    cov = unobserved_coverage(vmap, Cameras(K, torch.as_tensor(test), 8, 6), Cameras(K, torch.as_tensor(picks), 8, 6))
    assert cov.test_pixels == 3 * 48
    assert cov.unobserved_pixels == len(unobserved) > 0
    assert cov.covered_pixels == sum(v in reached for v in unobserved) > 0
    assert cov.to_dict()["covered_share"] == cov.covered_pixels / cov.unobserved_pixels
    assert cov.to_dict()["unobserved_share"] == len(unobserved) / (3 * 48)
    # No picks: nothing covered; the test views themselves as picks cover all of it.
    none = unobserved_coverage(vmap, Cameras(K, torch.as_tensor(test), 8, 6), Cameras(K, torch.zeros(0, 4, 4), 8, 6))
    assert none.covered_pixels == 0 and none.unobserved_pixels == cov.unobserved_pixels
    same = Cameras(K, torch.as_tensor(test), 8, 6)
    assert unobserved_coverage(vmap, same, same).covered_share == 1.0


@all_devices
def test_hole_map_closed_form_pending_gain(device):
    vmap = hole_map(device)
    assert vmap.classes[:, :, 0].tolist() == [[1, 1, 1], [1, 0, 1], [1, 1, 1]]
    cands = hole_candidates()
    render = render_gains(vmap, Cameras(HOLE_K, cands, 4, 4))
    assert (render.classes == 0).all() and (render.gain == 1.0).all()  # every ray stops in the hole
    pending = PendingViews(vmap)
    pending.add(Cameras(HOLE_K, cands[:1], 4, 4))
    gains, _ = image_gains(vmap, Cameras(HOLE_K, cands, 4, 4), pending=pending)
    # Seen from azimuth 0: a view from azimuth a gains (1 - cos a) / 2, up to the binning bound and
    # the +-1 deg spread of the rays.
    expected = (1 - np.cos(np.arange(8) * np.pi / 4)) / 2
    np.testing.assert_allclose(gains.cpu().numpy(), expected, atol=vmap.gain_error_bound + 0.02)
    assert gains[0] < 0.05 and gains[4] > 0.95
