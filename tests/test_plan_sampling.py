"""Semantic samples, the GMM and its degenerate cases, feasible headings, full poses, c decay."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from tests.plan_helpers import F, O, hand_built_map
from vista.geometry import pose6_to_c2w
from vista.plan import (
    GaussianMixture2D,
    feasible_headings,
    fit_gmm,
    flatten,
    full_poses,
    geometric_weight,
    semantic_samples,
)
from vista.plan.config import ScoreConfig


def _semantic_top():
    classes = np.full((8, 6, 3), F, dtype=np.int8)
    relevance = np.zeros(classes.shape, dtype=np.float32)
    values = {(1, 1): 3.0, (2, 4): 1.0, (6, 2): 2.0, (5, 5): 0.5, (0, 3): 0.25}
    for (i, j), v in values.items():
        classes[i, j, 1] = O
        relevance[i, j, 1] = v
    top = flatten(hand_built_map(classes, relevance=relevance), (0.1, 0.2), robot_radius=0.05)
    return top, values


def test_semantic_samples_top_m_and_proportions():
    top, values = _semantic_top()
    samples = semantic_samples(top, m=3, n=60000, seed=0)
    cells, _ = top.to_cell(samples)
    keys, counts = np.unique(cells, axis=0, return_counts=True)
    got = {tuple(k): c / len(samples) for k, c in zip(keys.tolist(), counts)}
    assert set(got) == {(1, 1), (6, 2), (2, 4)}  # the top 3 values only
    for cell, share in {(1, 1): 0.5, (6, 2): 2 / 6, (2, 4): 1 / 6}.items():
        assert got[cell] == pytest.approx(share, abs=0.01)
    np.testing.assert_allclose(samples, top.centres_of(cells))
    assert len(semantic_samples(top, m=10, n=5, seed=1, min_value=5.0)) == 0  # nothing above min_value
    np.testing.assert_array_equal(semantic_samples(top, 3, 50, seed=4), semantic_samples(top, 3, 50, seed=4))
    with pytest.raises(ValueError, match="m:"):
        semantic_samples(top, 0, 5, seed=0)


def test_gmm_fits_two_blobs_and_bic_chooses_two():
    rng = np.random.default_rng(0)
    a = rng.normal([1.0, 1.0], 0.1, (150, 2))
    b = rng.normal([4.0, 2.0], 0.1, (100, 2))
    gmm = fit_gmm(a, b, components=2, min_std=0.05, seed=0)
    assert gmm.case == "fit" and gmm.num_components == 2 and gmm.converged
    order = np.argsort(gmm.means[:, 0])
    np.testing.assert_allclose(gmm.means[order], [a.mean(0), b.mean(0)], atol=1e-3)
    np.testing.assert_allclose(gmm.weights[order], [0.6, 0.4], atol=1e-3)
    # The fitted covariance is the blob's sample covariance plus min_std^2 on the diagonal.
    np.testing.assert_allclose(gmm.covariances[order[0]], np.cov(a.T, bias=True) + 0.05**2 * np.eye(2), atol=1e-4)
    chosen = fit_gmm(a, b, bic_range=(1, 4), min_std=0.05, seed=0)
    assert chosen.case == "bic" and chosen.num_components == 2
    # Samples follow the mixture: the share near each blob matches its weight.
    draws = gmm.sample(20000, np.random.default_rng(1))
    near_a = np.linalg.norm(draws - [1.0, 1.0], axis=1) < 1.0
    assert near_a.mean() == pytest.approx(0.6, abs=0.015)
    # Density against the closed form of one isotropic component.
    single = GaussianMixture2D(np.ones(1), np.zeros((1, 2)), (0.5 * np.eye(2))[None])
    assert single.density([[1.0, 0.0]])[0] == pytest.approx(math.exp(-1.0) / (2 * math.pi * 0.5))


def test_gmm_degenerate_cases():
    # Fewer distinct points than components: as many components as points.
    few = fit_gmm(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[1.0, 0.0], [2.0, 3.0]]), components=5, min_std=0.1)
    assert few.case == "fewer_points" and few.num_components == 3
    assert np.all(np.linalg.eigvalsh(few.covariances) >= 0.1**2 - 1e-12)
    # All points equal: one component at the point, covariance min_std^2 I.
    same = fit_gmm(np.full((7, 2), 2.5), np.full((3, 2), 2.5), components=4, min_std=0.3)
    assert same.case == "single_point"
    np.testing.assert_array_equal(same.means, [[2.5, 2.5]])
    np.testing.assert_allclose(same.covariances[0], 0.09 * np.eye(2))
    # No frontier and no semantics: uniform over the reachable cells.
    support = np.array([[0.05, 0.05], [0.15, 0.05], [0.25, 0.35]])
    uniform = fit_gmm(np.zeros((0, 2)), np.zeros((0, 2)), reachable_xy=support)
    assert uniform.case == "uniform" and uniform.num_components == 0
    draws = uniform.sample(3000, np.random.default_rng(0))
    keys, counts = np.unique(draws, axis=0, return_counts=True)
    np.testing.assert_allclose(keys, support[np.lexsort(support.T[::-1])])
    assert counts.min() > 900
    np.testing.assert_allclose(uniform.density(support), 1 / 3)
    with pytest.raises(ValueError, match="no frontier cell, no semantic sample"):
        fit_gmm(np.zeros((0, 2)), np.zeros((0, 2)))
    # More points than max_points: a seeded subset of that size.
    many = fit_gmm(np.random.default_rng(0).random((500, 2)), np.zeros((0, 2)), max_points=64, seed=3)
    assert many.num_points == 64
    with pytest.raises(ValueError, match="frontier_xy"):
        fit_gmm(np.array([[np.nan, 0.0]]), np.zeros((0, 2)))
    with pytest.raises(ValueError, match="bic_range"):
        fit_gmm(np.ones((3, 2)), np.zeros((0, 2)), bic_range=(3, 1))


def _gmm_data(kind: str, rng: np.random.Generator, n: int = 1024) -> np.ndarray:
    """[n, 2] points: four anisotropic blobs, a collinear frontier with three repeated semantic
    cells (degenerate-ish), or uniform over a room."""
    if kind == "clustered":
        centres = rng.uniform(0.0, 12.0, (4, 2))
        return centres[rng.integers(0, 4, n)] + rng.normal(0.0, 0.3, (n, 2)) @ rng.normal(0.0, 1.0, (2, 2))
    if kind == "degenerate":
        line = np.stack([np.round(rng.uniform(0.0, 6.0, n - 300), 1) + 0.05, np.full(n - 300, 3.05)], axis=1)
        cells = np.array([[8.05, 1.05], [8.15, 1.05], [2.05, 9.95]])[rng.integers(0, 3, 300)]
        return np.concatenate([line, cells])
    return rng.uniform(0.0, 10.0, (n, 2))


@pytest.mark.parametrize("kind", ["clustered", "degenerate", "uniform"])
def test_em_matches_scikit_learn_from_the_same_start(kind):
    # Independent reference: scikit-learn's GaussianMixture from the same weights, means and
    # covariances reaches the same parameters after the same iterations.
    import warnings

    from sklearn.mixture import GaussianMixture

    from vista.plan.sampling import _bic, _em, _kmeans_plusplus

    rng = np.random.default_rng({"clustered": 0, "degenerate": 1, "uniform": 2}[kind])
    points = _gmm_data(kind, rng)
    reg = 0.2**2
    for size, tol, max_iter in ((2, 1e-3, 50), (4, 1e-3, 50), (6, 1e-3, 50), (4, 0.0, 7)):
        seeds = points[_kmeans_plusplus(points, size, rng)]
        weights, covariances = np.full(size, 1.0 / size), np.broadcast_to(reg * np.eye(2), (size, 2, 2))
        ours = _em(points, weights, seeds, covariances, reg_covar=reg, max_iter=max_iter, tol=tol)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the max_iter case warns by design
            ref = GaussianMixture(size, covariance_type="full", reg_covar=reg, max_iter=max_iter, tol=tol,
                                  weights_init=weights, means_init=seeds,
                                  precisions_init=np.linalg.inv(covariances)).fit(points)
        assert (ours.iterations, ours.converged) == (ref.n_iter_, ref.converged_)
        np.testing.assert_allclose(ours.weights, ref.weights_, rtol=0, atol=1e-6)
        np.testing.assert_allclose(ours.means, ref.means_, rtol=0, atol=1e-6)
        np.testing.assert_allclose(ours.covariances, ref.covariances_, rtol=0, atol=1e-6)
        assert ours.log_likelihood == pytest.approx(ref.score(points), abs=1e-6)
        assert _bic(ours, len(points)) == pytest.approx(ref.bic(points), rel=1e-9)
    assert not ours.converged and ours.iterations == 7


def test_fit_gmm_is_em_from_seeded_kmeans_plusplus():
    from vista.plan.sampling import _em, _kmeans_plusplus

    rng = np.random.default_rng(5)
    points = _gmm_data("clustered", rng, 600)
    gmm = fit_gmm(points[:400], points[400:], components=4, min_std=0.2, seed=11)
    seeds = points[_kmeans_plusplus(points, 4, np.random.default_rng(11))]  # fit_gmm's first draws
    direct = _em(points, np.full(4, 0.25), seeds, np.broadcast_to(0.2**2 * np.eye(2), (4, 2, 2)),
                 reg_covar=0.2**2, max_iter=50)
    np.testing.assert_array_equal(gmm.means, direct.means)
    np.testing.assert_array_equal(gmm.covariances, direct.covariances)
    assert gmm.converged == direct.converged and gmm.num_points == 600
    np.testing.assert_allclose(gmm.weights.sum(), 1.0)
    # k-means++ seeds: distinct, one in each of four far-apart tight blobs.
    blobs = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
    tight = blobs[np.arange(400) % 4] + rng.normal(0.0, 0.1, (400, 2))
    index = _kmeans_plusplus(tight, 4, np.random.default_rng(0))
    assert sorted(np.argmin(np.linalg.norm(tight[index, None] - blobs[None], axis=-1), axis=1)) == [0, 1, 2, 3]
    np.testing.assert_array_equal(index, _kmeans_plusplus(tight, 4, np.random.default_rng(0)))


@pytest.mark.parametrize("blobs", [1, 2, 3, 5])
def test_bic_chooses_what_scikit_learn_chooses(blobs):
    import warnings

    from sklearn.mixture import GaussianMixture

    rng = np.random.default_rng(blobs)
    centres = np.array([[1.0, 1.0], [6.0, 1.5], [2.0, 7.0], [8.0, 8.0], [4.5, 4.5]])[:blobs]
    points = centres[rng.integers(0, blobs, 800)] + rng.normal(0.0, 0.3, (800, 2))
    chosen = fit_gmm(points, np.zeros((0, 2)), bic_range=(1, 6), min_std=0.1, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bic = [GaussianMixture(k, covariance_type="full", reg_covar=0.01, init_params="k-means++", random_state=0)
               .fit(points).bic(points) for k in range(1, 7)]
    assert chosen.case == "bic" and chosen.num_components == 1 + int(np.argmin(bic)) == blobs


def test_headings_respect_the_yaw_rate_limit():
    rng = np.random.default_rng(0)
    xy = np.cumsum(rng.normal(0, 0.4, (40, 8, 2)), axis=1)
    look_at = rng.uniform(-3, 3, (5, 2))
    state = np.array([0.0, 0.0, 2.9])
    step = 0.35
    yaw = feasible_headings(xy, state, look_at, max_yaw_step=step, min_look_distance=0.5)
    full = np.concatenate([np.full((40, 1), state[2]), yaw], axis=1)
    change = np.remainder(np.diff(full, axis=1) + math.pi, 2 * math.pi) - math.pi
    assert np.abs(change).max() <= step + 1e-9
    assert np.isclose(np.abs(change), step).mean() > 0.2  # the limit binds often
    # Without a binding limit every yaw points at the nearest look-at point (>= 0.5 m away).
    free = feasible_headings(xy, state, look_at, max_yaw_step=10.0, min_look_distance=0.5)
    dist = np.linalg.norm(look_at[None, None] - xy[:, :, None], axis=-1)
    dist = np.where(dist >= 0.5, dist, np.inf)
    target = look_at[np.argmin(dist, axis=-1)]
    expected = np.arctan2(target[..., 1] - xy[..., 1], target[..., 0] - xy[..., 0])
    assert np.allclose(np.cos(free - expected), 1.0, atol=1e-9)
    # No look-at point: along the direction of travel; standing still keeps the yaw.
    straight = np.array([[[1.0, 1.0], [2.0, 1.0], [2.0, 1.0]]])
    travel = feasible_headings(straight, [0.0, 1.0, 0.0], np.zeros((0, 2)), max_yaw_step=10.0)
    np.testing.assert_allclose(travel, [[0.0, 0.0, 0.0]], atol=1e-12)
    up = np.array([[[0.0, 1.0], [0.0, 1.0]]])
    np.testing.assert_allclose(feasible_headings(up, [0.0, 0.0, 0.3], np.zeros((0, 2)), max_yaw_step=0.5),
                               [[0.8, 0.8]])


def test_full_poses_look_along_the_yaw():
    xy = np.array([[[1.0, 2.0], [1.5, 2.5]]])
    yaw = np.array([[0.3, -1.2]])
    poses = full_poses(xy, yaw, z=1.1, pitch=0.2)
    assert poses.shape == (1, 2, 6)
    np.testing.assert_allclose(poses[0, 1], [1.5, 2.5, 1.1, 0.0, 0.2, -1.2])
    c2w = pose6_to_c2w(torch.as_tensor(poses, dtype=torch.float64)).numpy()
    forward = c2w[0, :, :3, 2]  # the OpenCV z axis
    expected = np.stack([np.cos(0.2) * np.cos(yaw[0]), np.cos(0.2) * np.sin(yaw[0]), -np.sin(0.2) * np.ones(2)], 1)
    np.testing.assert_allclose(forward, expected, atol=1e-12)
    with pytest.raises(ValueError, match="yaw"):
        full_poses(xy, np.zeros((1, 3)), z=1.0, pitch=0.0)


def test_c_decays_as_the_papers_text():
    assert geometric_weight(2.0, 0.9, 0) == 2.0
    for i in (1, 5, 17):
        assert geometric_weight(2.0, 0.9, i) == pytest.approx(2.0 * 0.9**i, rel=1e-12)
        assert geometric_weight(2.0, 0.9, i + 1) / geometric_weight(2.0, 0.9, i) == pytest.approx(0.9)
    with pytest.raises(ValueError, match="replan_index"):
        geometric_weight(1.0, 0.9, -1)


def test_c_floor_holds_the_geometric_weight_once_the_decay_reaches_it():
    floor = 0.5
    crossing = math.ceil(math.log(floor / 2.0) / math.log(0.9))  # first i with 2 * 0.9^i <= floor
    for i in range(crossing + 5):
        assert geometric_weight(2.0, 0.9, i, floor) == pytest.approx(max(2.0 * 0.9**i, floor), rel=1e-12)
    assert geometric_weight(2.0, 0.9, crossing - 1, floor) > floor
    assert geometric_weight(2.0, 0.9, crossing, floor) == floor
    with pytest.raises(ValueError, match=r"c_min: expected a floor in \[0, c"):
        ScoreConfig(c=1.0, c_min=1.5)


def test_sample_trajectories_collapse_equals_brute_force():
    from tests.plan_helpers import maze, top_from_classes
    from vista.plan import horizon_waypoints, sample_trajectories, shortest_paths

    big = np.kron(maze(), np.ones((3, 3), dtype=np.int8))
    top = top_from_classes(big, radius=0.06)
    paths = shortest_paths(top, top.centres_of(np.array([4, 16])))
    reach = top.centres_of(np.argwhere(paths.reachable))
    gmm = GaussianMixture2D(np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2, 2)), support=reach, case="uniform")
    got = sample_trajectories(paths, gmm, count=200, waypoints=6, spacing=0.3, seed=5)
    # Reference: every drawn target's horizon, then unique waypoint sets in first-seen order.
    goals = paths.snap(gmm.sample(200, np.random.default_rng(5)))
    xy, _ = horizon_waypoints(paths, goals, 6, 0.3)
    _, first = np.unique(np.round(xy.reshape(200, -1), 6), axis=0, return_index=True)
    np.testing.assert_allclose(got.xy, xy[np.sort(first)], atol=1e-12)
    assert got.duplicates == 200 - len(first) and got.drawn == 200
    assert len(first) < 200  # targets beyond the horizon share path prefixes


def test_first_of_equal_rows_is_uniques_first_occurrences():
    from vista.plan.sampling import _first_of_equal_rows

    rng = np.random.default_rng(8)
    for n, d in ((1, 16), (50, 4), (300, 16)):
        rows = np.round(rng.integers(0, 3, (n, d)) * 0.1 + rng.integers(0, 2, (n, 1)) * 1e-7, 6)
        rows[rows == 0.0] = -0.0 if n == 50 else 0.0  # -0.0 equals 0.0, as in np.unique
        _, first = np.unique(rows, axis=0, return_index=True)
        np.testing.assert_array_equal(_first_of_equal_rows(rows), np.sort(first))
    assert len(_first_of_equal_rows(np.zeros((0, 16)))) == 0
