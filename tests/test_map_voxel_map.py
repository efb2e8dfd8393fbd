"""VoxelMap: points, carving, closed-form gains, rendering, relevance, rolling grid, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.helpers import all_devices
from tests.map_helpers import K_SMALL, ring_candidates, voxel_scene
from tests.map_reference import reference_cast, reference_integrate, reference_rays, reference_walk
from vista.cameras import Cameras
from vista.geometry import look_at
from vista.map.voxel_map import VoxelMap
from vista.score.gain import image_gains, render_gains
from vista.semantic.relevance import voxel_relevance
from vista.splat.snapshot import MapSnapshot

K_ONE = np.array([[100.0, 0.0, 0.5], [0.0, 100.0, 0.5], [0.0, 0.0, 1.0]])  # 1 x 1: the axis ray


@all_devices
def test_points_give_occupancy_mean_colour_and_feature(device):
    vmap, points, colors, features, _ = voxel_scene(device)
    ijk = np.floor(points / 0.25).astype(int)
    keys = {tuple(v) for v in ijk}
    occupied = vmap.occupied_indices().cpu().numpy()
    assert {tuple(v) for v in occupied} == keys
    assert (vmap.classes.cpu().numpy() == 2).sum() == len(keys)
    order = {tuple(v): n for n, v in enumerate(occupied)}
    expected_color = np.zeros((len(keys), 3))
    expected_feat = np.zeros((len(keys), 5))
    counts = np.zeros(len(keys))
    rows = np.array([order[tuple(v)] for v in ijk])
    np.add.at(expected_color, rows, colors)
    np.add.at(expected_feat, rows, features)
    np.add.at(counts, rows, 1)
    np.testing.assert_array_equal(vmap.point_counts.cpu().numpy(), counts)
    np.testing.assert_allclose(vmap.colors.cpu().numpy(), expected_color / counts[:, None], atol=1e-5)
    np.testing.assert_allclose(vmap.features.cpu().numpy(), expected_feat / counts[:, None], atol=1e-5)
    # Points outside the grid are counted, not integrated.
    assert vmap.integrate_points([[5.0, 5.0, 5.0], [0.1, 0.1, 0.1]]) == 1
    assert vmap.points_outside == 1


@all_devices
def test_carving_and_directions_match_reference(device):
    vmap, _, _, _, c2w = voxel_scene(device)
    occupied = vmap.classes.cpu().numpy() == 2
    steps = vmap.integrate_cameras(Cameras(K_SMALL, c2w, 8, 6), return_steps=True).reshape(-1).cpu().numpy()
    origins, dirs = reference_rays(K_SMALL, c2w.astype(np.float32), 8, 6)
    classes, _, bins = reference_integrate(vmap.lower, 0.25, vmap.dims, occupied, origins, dirs)
    # Voxels visited per ray: up to and including the occupied voxel that ends it.
    expected_steps = []
    for o, d in zip(origins, dirs):
        walk = [v for v, _ in reference_walk(vmap.lower, 0.25, vmap.dims, o, d)]
        ends = [n for n, v in enumerate(walk) if occupied[v]]
        expected_steps.append(ends[0] + 1 if ends else len(walk))
    np.testing.assert_array_equal(steps, expected_steps)
    got = vmap.classes.cpu().numpy()
    np.testing.assert_array_equal(got, classes)
    assert (classes == 0).sum() > 10 and (classes == 1).sum() > 10  # occlusion left voxels unobserved
    masks = vmap.direction_masks().cpu().numpy()
    for n, voxel in enumerate(map(tuple, vmap.occupied_indices().cpu().numpy())):
        assert set(np.flatnonzero(masks[n]).tolist()) == bins.get(voxel, set()), voxel


@all_devices
def test_occlusion_voxels_behind_the_wall_stay_unobserved(device):
    vmap = VoxelMap([0.0, 0.0, 0.0], [3.0, 1.0, 1.0], 1.0, device=device)
    vmap.integrate_points([[1.5, 0.5, 0.5]])
    vmap.integrate_cameras(Cameras(K_ONE, look_at([10.0, 0.5, 0.5], [0.0, 0.5, 0.5])[None], 1, 1))
    assert vmap.classes[:, 0, 0].tolist() == [0, 2, 1]
    assert vmap.stored_directions([1, 0, 0]).tolist() == [[-1.0, 0.0, 0.0]]
    # A training ray that passes its draw distance first carves up to it and registers nothing.
    short = VoxelMap([0.0, 0.0, 0.0], [3.0, 1.0, 1.0], 1.0, device=device)
    short.integrate_points([[0.5, 0.5, 0.5]])
    short.integrate_cameras(Cameras(K_ONE, look_at([3.5, 0.5, 0.5], [0.0, 0.5, 0.5])[None], 1, 1), far=1.6)
    assert short.classes[:, 0, 0].tolist() == [2, 1, 1]
    assert short.stored_directions([0, 0, 0]).shape == (0, 3)


@all_devices
def test_recursive_integration_equals_one_batch(device):
    a, *_, c2w = voxel_scene(device)
    b, *_ = voxel_scene(device)
    a.integrate_cameras(Cameras(K_SMALL, c2w, 8, 6))
    b.integrate_cameras(Cameras(K_SMALL, c2w[1:], 8, 6))
    b.integrate_cameras(Cameras(K_SMALL, c2w[:1], 8, 6))
    assert torch.equal(a.classes, b.classes)
    assert torch.equal(a.direction_masks(), b.direction_masks())


def _closed_form_map(device):
    """3 x 3 x 1 grid of 1 m voxels; occupied (0, 2, 0) seen only from +x, occupied (0, 1, 0)
    hidden behind occupied (1, 1, 0), which is also seen from +x."""
    vmap = VoxelMap([0.0, 0.0, 0.0], [3.0, 3.0, 1.0], 1.0, device=device)
    vmap.integrate_points([[0.5, 2.5, 0.5], [0.5, 1.5, 0.5], [1.5, 1.5, 0.5]], rgb=[[1, 0, 0], [0, 1, 0], [0, 0, 1]])
    train = look_at([[10.0, 2.5, 0.5], [10.0, 1.5, 0.5]], [[0.0, 2.5, 0.5], [0.0, 1.5, 0.5]])
    vmap.integrate_cameras(Cameras(K_ONE, train, 1, 1))
    return vmap


@all_devices
def test_closed_form_gains(device):
    vmap = _closed_form_map(device)
    eyes = [[10.0, 2.5, 0.5], [-10.0, 2.5, 0.5], [0.5, 10.0, 0.5], [0.5, -10.0, 0.5],
            [10.0, 2.5, 0.5], [10.0, 1.5, 0.5], [-10.0, 1.5, 0.5]]
    targets = [[0.0, 2.5, 0.5], [5.0, 2.5, 0.5], [0.5, 0.0, 0.5], [0.5, 5.0, 0.5],
               [20.0, 2.5, 0.5], [0.0, 1.5, 0.5], [5.0, 1.5, 0.5]]
    out = render_gains(vmap, Cameras(K_ONE, look_at(eyes, targets), 1, 1))
    # along the stored view, against it, across it, an unobserved voxel, a miss,
    # the occluder (not the voxel behind it), a voxel that no training ray reached.
    assert out.gain.flatten().tolist() == [0.0, 1.0, 0.5, 1.0, 0.0, 0.0, 1.0]
    assert out.classes.flatten().tolist() == [2, 2, 2, 0, -1, 2, 2]
    np.testing.assert_allclose(out.depth.flatten().cpu().numpy(), [9.0, 10.0, 7.0, 10.0, 0.0, 8.0, 10.0], atol=1e-5)
    np.testing.assert_allclose(out.color.reshape(-1, 3).cpu().numpy(),
                               [[1, 0, 0], [1, 0, 0], [1, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 1], [0, 1, 0]])
    gains, _ = image_gains(vmap, Cameras(K_ONE, look_at(eyes, targets), 1, 1))
    assert gains.tolist() == [0.0, 1.0, 0.5, 1.0, 0.0, 0.0, 1.0]
    # A draw distance short of the voxel: the ray passes far and gains 0.
    short = render_gains(vmap, Cameras(K_ONE, look_at(eyes[:1], targets[:1]), 1, 1), far=7.5)
    assert short.gain.item() == 0.0 and short.classes.item() == -1


@all_devices
def test_render_matches_reference_cast(device):
    vmap, *_, c2w = voxel_scene(device)
    vmap.integrate_cameras(Cameras(K_SMALL, c2w, 8, 6))
    classes = vmap.classes.cpu().numpy()
    vmap.set_relevance(torch.arange(vmap.num_occupied, dtype=torch.float32) / vmap.num_occupied)
    cands = ring_candidates(3, 5)
    out = render_gains(vmap, Cameras(K_SMALL, cands, 8, 6))
    origins, dirs = reference_rays(K_SMALL, cands.astype(np.float32), 8, 6)
    masks = vmap.direction_masks().cpu().numpy()
    centers = vmap._bin_centers.cpu().numpy().astype(float)
    index = {tuple(v): n for n, v in enumerate(vmap.occupied_indices().cpu().numpy())}
    relevance = vmap.relevance.cpu().numpy()
    gains, depth, sem = [], [], []
    for o, d in zip(origins, dirs):
        stop = reference_cast(vmap.lower, 0.25, vmap.dims, classes, o, d)
        if stop is None:
            gains.append(0.0), depth.append(0.0), sem.append(0.0)
            continue
        voxel, t = stop
        depth.append(t)
        if classes[voxel] == 0:
            gains.append(1.0), sem.append(0.0)
            continue
        stored = centers[masks[index[voxel]]]
        gains.append(1.0 if len(stored) == 0 else (1.0 - (stored @ d).max()) / 2.0)
        sem.append(relevance[index[voxel]])
    np.testing.assert_allclose(out.gain.flatten().cpu().numpy(), gains, atol=1e-5)
    np.testing.assert_allclose(out.depth.flatten().cpu().numpy(), depth, atol=1e-4)
    np.testing.assert_allclose(out.semantic.flatten().cpu().numpy(), sem, atol=1e-6)
    assert 0.05 < np.mean(gains) < 0.95


@all_devices
def test_batched_equals_one_camera_at_a_time(device):
    vmap, *_, c2w = voxel_scene(device)
    vmap.integrate_cameras(Cameras(K_SMALL, c2w, 8, 6))
    voxel_relevance(vmap, np.ones(5), mode="cosine")
    cands = torch.as_tensor(ring_candidates(6, 7))
    batch = render_gains(vmap, Cameras(K_SMALL, cands, 8, 6))
    gains, sems = image_gains(vmap, Cameras(K_SMALL, cands, 8, 6))
    for b in range(6):
        one = render_gains(vmap, Cameras(K_SMALL, cands[b : b + 1], 8, 6))
        for name in ("gain", "semantic", "depth", "color", "classes"):
            assert torch.equal(getattr(batch, name)[b : b + 1], getattr(one, name)), name
        g, s = image_gains(vmap, Cameras(K_SMALL, cands[b : b + 1], 8, 6))
        assert torch.equal(g, gains[b : b + 1]) and torch.equal(s, sems[b : b + 1])
    torch.testing.assert_close(gains, batch.gain.mean((1, 2)), atol=1e-6, rtol=0)
    torch.testing.assert_close(sems, batch.semantic.mean((1, 2)), atol=1e-6, rtol=0)
    strided = image_gains(vmap, Cameras(K_SMALL, cands, 8, 6), pixel_stride=3)[0]
    torch.testing.assert_close(strided, batch.gain[:, ::3, ::3].mean((1, 2)), atol=1e-6, rtol=0)


@all_devices
def test_query_relevance(device):
    """vista.semantic.voxel_relevance, the one relevance of a VoxelMap, against numpy."""
    vmap, *_ = voxel_scene(device)
    feats = vmap.features.cpu().numpy()
    query = np.array([1.0, -0.5, 0.2, 0.0, 0.3])
    negatives = np.array([[0.1, 1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0, 0.0]])
    unit = feats / np.linalg.norm(feats, axis=1, keepdims=True)
    cos = unit @ (query / np.linalg.norm(query))
    voxel_relevance(vmap, query, mode="cosine")
    np.testing.assert_allclose(vmap.relevance.cpu().numpy(), np.maximum(cos, 0), atol=1e-5)
    cos_neg = unit @ (negatives / np.linalg.norm(negatives, axis=1, keepdims=True)).T
    for temperature in (10.0, 1.0):
        voxel_relevance(vmap, query, negatives, temperature=temperature)
        pos, neg = np.exp(temperature * cos)[:, None], np.exp(temperature * cos_neg)
        np.testing.assert_allclose(vmap.relevance.cpu().numpy(), (pos / (pos + neg)).min(1), atol=1e-5)
    # A dense grid of values is read at the occupied voxels.
    grid = np.random.default_rng(0).random(vmap.dims)
    vmap.set_relevance(grid)
    ijk = vmap.occupied_indices().cpu().numpy()
    np.testing.assert_allclose(vmap.relevance.cpu().numpy(), grid[tuple(ijk.T)], atol=1e-6)
    occupied = vmap.classes.cpu().numpy() == 2
    np.testing.assert_allclose(vmap.relevance_grid().cpu().numpy(), np.where(occupied, grid, 0.0), atol=1e-6)


@all_devices
def test_voxels_without_a_feature_direction_do_not_score(device):
    """A voxel that received no feature, or features that cancel, scores 0 (LERF would give a
    zero vector 0.5); the others score as their mean feature."""
    vmap = VoxelMap([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 0.25, device=device)
    f = np.array([0.3, -1.0, 0.5, 0.2])
    vmap.integrate_points([[0.1, 0.1, 0.1], [0.15, 0.1, 0.1], [0.6, 0.6, 0.6]], features=[f, -f, 2 * f])
    vmap.integrate_points([[0.9, 0.1, 0.1]])  # occupied, no feature
    query, negatives = np.array([0.2, -1.0, 0.4, 0.0]), np.array([[1.0, 0.0, 0.0, 0.0]])
    values = voxel_relevance(vmap, query, negatives).cpu().numpy()
    slot = {tuple(v): n for n, v in enumerate(vmap.occupied_indices().cpu().numpy())}
    assert values[slot[(0, 0, 0)]] == 0.0 and values[slot[(3, 0, 0)]] == 0.0
    unit = f / np.linalg.norm(f)
    s, s_neg = unit @ query / np.linalg.norm(query), unit @ negatives[0]
    assert values[slot[(2, 2, 2)]] == pytest.approx(1 / (1 + np.exp(-10 * (s - s_neg))), abs=1e-6)
    np.testing.assert_allclose(vmap.feature_sums.cpu().numpy()[slot[(2, 2, 2)]], 2 * f, atol=1e-6)


@all_devices
def test_locate_gives_the_occupied_slot_of_each_point(device):
    vmap, points, *_ = voxel_scene(device)
    slots = vmap.locate(np.concatenate([points, [[5.0, 0.5, 0.5], [1.9, 1.9, 0.9]]])).cpu().numpy()
    slot = {tuple(v): n for n, v in enumerate(vmap.occupied_indices().cpu().numpy())}
    expected = [slot[tuple(v)] for v in np.floor(points / 0.25).astype(int)]  # brute force, as in the test above
    np.testing.assert_array_equal(slots[:-2], expected)
    assert slots[-2] == -1 and (7, 7, 3) not in slot and slots[-1] == -1  # outside; inside but not occupied


@all_devices
def test_recenter_keeps_overlap_and_clears_new_cells(device):
    vmap, *_, c2w = voxel_scene(device)
    vmap.integrate_cameras(Cameras(K_SMALL, c2w, 8, 6))
    vmap.set_relevance(torch.rand(vmap.num_occupied, generator=torch.Generator().manual_seed(0)))
    before_classes = vmap.classes.cpu().numpy()
    before = {tuple(v): n for n, v in enumerate(vmap.occupied_indices().cpu().numpy())}
    old = {name: getattr(vmap, name).cpu().numpy() for name in ("colors", "relevance", "point_counts", "features")}
    old_masks = vmap.direction_masks().cpu().numpy()
    shift = vmap.recenter(vmap.center + np.array([0.5, -0.25, 0.1]))
    assert shift.tolist() == [2, -1, 0]
    np.testing.assert_allclose(vmap.lower, [0.5, -0.25, 0.0])
    after_classes = vmap.classes.cpu().numpy()
    np.testing.assert_array_equal(after_classes[:6, 1:, :], before_classes[2:, :7, :])
    assert (after_classes[6:] == 0).all() and (after_classes[:, 0] == 0).all()
    kept = {k: v for k, v in before.items() if k[0] >= 2 and k[1] <= 6}
    assert vmap.num_occupied == len(kept)
    indices = vmap.occupied_indices().cpu().numpy()
    new = {name: getattr(vmap, name).cpu().numpy() for name in old}
    masks = vmap.direction_masks().cpu().numpy()
    for n, (i, j, k) in enumerate(indices):
        src = before[(i + 2, j - 1, k)]
        for name in old:
            np.testing.assert_array_equal(new[name][n], old[name][src])
        np.testing.assert_array_equal(masks[n], old_masks[src])
    # The map keeps working after the shift: a new point lands in a new cell of the grid.
    vmap.integrate_points([[2.4, 1.6, 0.6]], rgb=[[0.2, 0.4, 0.6]])
    assert vmap.classes[7, 7, 2] == 2
    np.testing.assert_allclose(vmap.colors[-1].cpu().numpy(), [0.2, 0.4, 0.6])
    # A shift larger than the grid empties it.
    vmap.recenter(vmap.center + 100.0)
    assert vmap.num_occupied == 0 and int(vmap.classes.abs().sum()) == 0


@all_devices
def test_from_snapshot_equals_manual_build(device):
    rng = np.random.default_rng(2)
    means = torch.as_tensor(rng.uniform([0.3, 0.3, 0.1], [1.7, 1.7, 0.8], size=(300, 3)), dtype=torch.float32)
    opac = torch.as_tensor(rng.uniform(0, 1, 300), dtype=torch.float32)
    colors = torch.rand(300, 3, generator=torch.Generator().manual_seed(1))
    c2w = torch.as_tensor(ring_candidates(2, 1))
    snap = MapSnapshot(means, colors, opac, None, Cameras(K_SMALL, c2w, 8, 6))
    vmap = VoxelMap.from_snapshot(snap, 0.25, lower=[0, 0, 0], upper=[2, 2, 1], device=device, min_opacity=0.5)
    manual = VoxelMap([0, 0, 0], [2, 2, 1], 0.25, device=device)
    keep = opac >= 0.5
    manual.integrate_points(means[keep], colors[keep])
    manual.integrate_cameras(snap.cameras)
    assert torch.equal(vmap.classes, manual.classes)
    assert torch.equal(vmap.direction_masks(), manual.direction_masks())
    # rebuild forgets the old content.
    moved = MapSnapshot(means[:10] + 0.1, colors[:10], opac[:10] * 0 + 1, None, snap.cameras)
    vmap.rebuild(moved)
    assert vmap.num_occupied == len({tuple(v) for v in np.floor((means[:10].numpy() + 0.1) / 0.25).astype(int)})
    auto = VoxelMap.from_snapshot(snap, 0.1, device=device)
    assert (auto.lower < means.min(0).values.numpy()).all() and (auto.upper > means.max(0).values.numpy()).all()


def test_bad_input_raises_clear_errors():
    with pytest.raises(ValueError, match="upper"):
        VoxelMap([0, 0, 0], [1, 0, 1], 0.1, device="cpu")
    with pytest.raises(ValueError, match="voxel_size"):
        VoxelMap([0, 0, 0], [1, 1, 1], 0.0, device="cpu")
    with pytest.raises(ValueError, match="max_directions"):
        VoxelMap([0, 0, 0], [1, 1, 1], 0.1, device="cpu", max_directions=100)
    vmap = VoxelMap([0, 0, 0], [1, 1, 1], 0.25, device="cpu")
    with pytest.raises(ValueError, match="empty point cloud"):
        vmap.integrate_points(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="xyz"):
        vmap.integrate_points(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="rgb"):
        vmap.integrate_points(np.zeros((4, 3)), rgb=np.zeros((3, 3)))
    vmap.integrate_points(np.full((2, 3), 0.5), features=np.ones((2, 4)))
    with pytest.raises(ValueError, match="features"):
        vmap.integrate_points(np.full((2, 3), 0.5), features=np.ones((2, 3)))
    pose = look_at([2.0, 0.5, 0.5], [0.5, 0.5, 0.5])[None].clone()
    nan_pose = pose.clone()
    nan_pose[0, 0, 3] = float("nan")
    with pytest.raises(ValueError, match="c2w.*NaN"):
        vmap.integrate_cameras(Cameras(K_SMALL, nan_pose, 8, 6))
    with pytest.raises(ValueError, match="c2w.*NaN"):
        render_gains(vmap, Cameras(K_SMALL, nan_pose, 8, 6))
    with pytest.raises(ValueError, match=r"c2w: expected shape \[B, 4, 4\]"):
        image_gains(vmap, Cameras(K_SMALL, pose[:, :3], 8, 6))
    with pytest.raises(ValueError, match="cameras: expected a vista.cameras.Cameras"):
        vmap.integrate_cameras(pose)
    with pytest.raises(ValueError, match="cameras: expected at least one camera"):
        vmap.first_hits(Cameras(K_SMALL, pose[:0], 8, 6))
    with pytest.raises(ValueError, match="voxel_map: expected a vista.map.VoxelMap"):
        image_gains(None, Cameras(K_SMALL, pose, 8, 6))
    with pytest.raises(ValueError, match="pending: expected a vista.score.PendingViews"):
        render_gains(vmap, Cameras(K_SMALL, pose, 8, 6), pending="none")
    with pytest.raises(ValueError, match="orthonormal"):
        render_gains(vmap, Cameras(K_SMALL, pose * 2.0, 8, 6))
    with pytest.raises(ValueError, match="K"):
        render_gains(vmap, Cameras(K_SMALL[:2], pose, 8, 6))
    with pytest.raises(ValueError, match="width"):
        render_gains(vmap, Cameras(K_SMALL, pose, 0, 6))
    with pytest.raises(ValueError, match="far"):
        render_gains(vmap, Cameras(K_SMALL, pose, 8, 6), far=-1.0)
    with pytest.raises(ValueError, match="values"):
        vmap.set_relevance(np.ones(7))
    with pytest.raises(ValueError, match="query: expected shape"):
        voxel_relevance(vmap, np.ones(3), mode="cosine")
    with pytest.raises(ValueError, match="voxel_map: the map has no features"):
        voxel_relevance(VoxelMap([0, 0, 0], [1, 1, 1], 0.25, device="cpu"), np.ones(3))
    with pytest.raises(ValueError, match="center"):
        vmap.recenter([0.0, float("nan"), 0.0])
