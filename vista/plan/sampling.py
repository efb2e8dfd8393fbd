"""VISTA-Plan's sampling steps: semantic samples, the target GMM, trajectories and headings.

    d_s = semantic_samples(top, m=64, n=128, seed=rng)
    gmm = fit_gmm(front.xy, d_s, components=4, reachable_xy=top.centres_of(np.argwhere(paths.reachable)))
    trajectories = sample_trajectories(paths, gmm, count=256, waypoints=8, spacing=0.5, seed=rng)
    yaw = feasible_headings(trajectories.xy, state, look_at, max_yaw_step=1.0)
    poses = full_poses(trajectories.xy, yaw, z=1.0, pitch=0.0)       # [T, P, 6]

Every function is vectorised over cells, samples and trajectories; the only Python loops run
over the P waypoints of the horizon (the yaw-rate recursion), over the few GMM sizes that BIC
compares, the EM iterations and the k-means++ seeds.

Decisions (GMM, `fit_gmm`):
- The mixture is fitted to the frontier cells and the semantic samples together (paper), at
  most `max_points` of them (a seeded subset when there are more; the EM cost grows with them).
- The EM is our own numpy code for 2-D full covariances (`_em`), scikit-learn's GaussianMixture
  iteration (k-means++ seeds, reg_covar, tol 1e-3 on the mean log-likelihood, BIC) without its
  per-call overhead: the tests compare it with scikit-learn from the same start. Each replan
  fits from scratch (no warm start from the last mixture: the planner keeps no state).
- `min_std` is added to every covariance's diagonal as variance (scikit-learn's `reg_covar`):
  no component is narrower than about one cell, so repeated points (categorical samples of the
  same cell) and collinear frontiers stay well conditioned.
- Degenerate inputs: no frontier and no semantic sample -> uniform over `reachable_xy`
  (case "uniform"; ValueError without it); all points equal -> one component at the point with
  covariance min_std^2 I ("single_point"); fewer distinct points than components -> as many
  components as distinct points ("fewer_points"; BIC's range is capped the same way).
Decisions (headings, `feasible_headings`): each waypoint looks at the nearest look-at point
(frontier centroids and GMM means) at least `min_look_distance` away, or along its direction of
travel when there is none (or, standing still, keeps the previous yaw); consecutive yaws, the
robot's current yaw first, differ by at most `max_yaw_step` = yaw-rate limit x time per waypoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vista.plan.paths import ShortestPaths, horizon_waypoints
from vista.plan.types import GaussianMixture2D, TopDownMap, _finite_array

__all__ = ["TrajectorySamples", "feasible_headings", "fit_gmm", "full_poses", "sample_trajectories",
           "semantic_samples"]


def _rng(seed) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None:
        raise ValueError("seed: expected an int, a sequence of ints or a numpy Generator, got None")
    return np.random.default_rng(seed)


def _count(value, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name}: expected an int >= {minimum}, got {value!r}")
    return int(value)


def semantic_samples(top: TopDownMap, m: int, n: int, seed, *, min_value: float = 0.0) -> np.ndarray:
    """n samples [n, 2] (cell centres, metres) of the categorical distribution over the top-m
    cells by semantic value, with probabilities proportional to their values.

    Only cells with value > min_value compete; none: an empty [0, 2] array. Ties at the m-th
    value go to the cell first in C order.
    """
    m, n = _count(m, "m"), _count(n, "n", 0)
    values = top.semantic.reshape(-1).astype(np.float64)
    if not np.all(np.isfinite(values)):
        raise ValueError("top.semantic: contains NaN or infinite values")
    candidates = np.flatnonzero(values > min_value)
    if len(candidates) == 0 or n == 0:
        return np.zeros((0, 2))
    order = np.argsort(-values[candidates], kind="stable")[:m]
    chosen = candidates[order]
    weights = values[chosen]
    probabilities = weights / weights.sum()
    picks = _rng(seed).choice(len(chosen), size=n, p=probabilities)
    cells = np.stack([chosen[picks] // top.shape[1], chosen[picks] % top.shape[1]], axis=-1)
    return top.centres_of(cells)


_LOG_2PI = math.log(2 * math.pi)


def _kmeans_plusplus(points: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """[k] int64 indices into points [N, 2] of k-means++ seeds (greedy k-means++ as in
    scikit-learn's `kmeans_plusplus`: 2 + floor(ln k) candidates per seed, the one leaving the
    smallest potential kept). The loop runs over the k seeds, each step vectorised over points."""
    n = len(points)
    x, y = points[:, 0], points[:, 1]
    trials = 2 + int(math.log(k))
    index = np.empty(k, dtype=np.int64)
    index[0] = rng.integers(n)
    closest = (x - x[index[0]]) ** 2 + (y - y[index[0]]) ** 2  # [N] squared distance to the nearest seed
    for c in range(1, k):
        cumulative = np.cumsum(closest)
        # side="right": a candidate always carries potential (never a point already at a seed).
        candidates = np.minimum(np.searchsorted(cumulative, rng.random(trials) * cumulative[-1], side="right"), n - 1)
        distances = np.minimum(closest, (x - x[candidates, None]) ** 2 + (y - y[candidates, None]) ** 2)  # [trials, N]
        best = int(np.argmin(distances.sum(1)))
        closest = distances[best]
        index[c] = candidates[best]
    return index


def _features(centred: np.ndarray) -> np.ndarray:
    """[6, N] (x^2, xy, y^2, x, y, 1) of points [N, 2]: a 2-D Gaussian's log density is linear in them."""
    x, y = centred[:, 0], centred[:, 1]
    return np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)])


def _log_density_coefficients(weights, mx, my, cxx, cxy, cyy) -> np.ndarray:
    """[6, C]: coefficients.T @ features = log(w_c N(x | mu_c, Sigma_c)) [C, N], from the weights,
    mean coordinates and covariance entries [C] of the components."""
    det = cxx * cyy - cxy * cxy
    p00, p01, p11 = cyy / det, -cxy / det, cxx / det  # the precision matrix
    lx, ly = p00 * mx + p01 * my, p01 * mx + p11 * my  # precision @ mean
    const = np.log(weights) - _LOG_2PI - 0.5 * np.log(det) - 0.5 * (mx * lx + my * ly)
    return np.array([-0.5 * p00, -p01, -0.5 * p11, lx, ly, const])


def _responsibilities(features: np.ndarray, coefficients: np.ndarray) -> tuple[np.ndarray, float]:
    """(responsibilities [C, N], mean log-likelihood of the points) (EM's E-step) of features
    [6, N] under the mixture of `_log_density_coefficients` [6, C]."""
    log_prob = coefficients.T @ features  # [C, N]
    top = log_prob.max(axis=0)
    prob = np.exp(log_prob - top)
    total = prob.sum(axis=0)
    prob /= total
    return prob, float((top.sum() + np.log(total).sum()) / features.shape[1])


@dataclass
class _EMResult:
    """The mixture `_em` ends with, and how it ended."""

    weights: np.ndarray  # [C]
    means: np.ndarray  # [C, 2]
    covariances: np.ndarray  # [C, 2, 2]
    converged: bool
    iterations: int
    log_likelihood: float  # mean over the points, at the returned parameters


def _em(points: np.ndarray, weights, means, covariances, *, reg_covar: float, max_iter: int,
        tol: float = 1e-3) -> _EMResult:
    """EM for a 2-D full-covariance Gaussian mixture from the given start, scikit-learn's
    GaussianMixture iteration: at most max_iter (E-step, M-step) rounds, reg_covar added to
    every covariance's diagonal, stop once the mean log-likelihood of the E-step changes by
    less than tol. Every step is vectorised over points and components (in the features of
    `_features` each step is one [C, 6] x [6, N] or [C, N] x [N, 6] product).

    Args:
        points: [N, 2]; weights: [C]; means: [C, 2]; covariances: [C, 2, 2] (the start).
    """
    centre = points.mean(axis=0)  # moments about the data's mean: no cancellation far from the origin
    features = _features(points - centre)  # [6, N]
    features_t = np.ascontiguousarray(features.T)  # [N, 6]
    weights = np.asarray(weights, dtype=np.float64)
    mx, my = (np.asarray(means, dtype=np.float64) - centre).T
    covariances = np.asarray(covariances, dtype=np.float64)
    cxx, cxy, cyy = covariances[:, 0, 0], covariances[:, 0, 1], covariances[:, 1, 1]
    eps = 10 * np.finfo(np.float64).eps  # scikit-learn's guard against empty components
    lower_bound, converged, iteration = -np.inf, False, 0
    for iteration in range(1, max_iter + 1):  # EM iterations, not data
        coefficients = _log_density_coefficients(weights, mx, my, cxx, cxy, cyy)
        resp, mean_log_likelihood = _responsibilities(features, coefficients)
        sxx, sxy, syy, sx, sy, mass = (resp @ features_t).T  # [C] each: sums of r x^2, r xy, r y^2, r x, r y, r
        count = mass + eps
        weights = count / count.sum()
        mx, my = sx / count, sy / count
        # sum_n r (x - m)(x - m)^T / count, expanded in the moments.
        cxx = (sxx - 2 * mx * sx + mx * mx * mass) / count + reg_covar
        cxy = (sxy - mx * sy - my * sx + mx * my * mass) / count
        cyy = (syy - 2 * my * sy + my * my * mass) / count + reg_covar
        change = mean_log_likelihood - lower_bound
        lower_bound = mean_log_likelihood
        if abs(change) < tol:
            converged = True
            break
    _, log_likelihood = _responsibilities(features, _log_density_coefficients(weights, mx, my, cxx, cxy, cyy))
    return _EMResult(weights=weights, means=np.stack([mx, my], axis=1) + centre,
                     covariances=np.stack([cxx, cxy, cxy, cyy], axis=1).reshape(-1, 2, 2), converged=converged,
                     iterations=iteration, log_likelihood=log_likelihood)


def _fit_mixture(points: np.ndarray, size: int, reg_covar: float, max_iter: int, rng: np.random.Generator) -> _EMResult:
    """EM from k-means++ seeds: each seed a component with weight 1 / size and covariance reg_covar I."""
    seeds = points[_kmeans_plusplus(points, size, rng)]
    return _em(points, np.full(size, 1.0 / size), seeds, np.broadcast_to(reg_covar * np.eye(2), (size, 2, 2)),
               reg_covar=reg_covar, max_iter=max_iter)


def _bic(fit: _EMResult, num_points: int) -> float:
    """Bayesian information criterion of a 2-D full-covariance mixture (scikit-learn's `bic`):
    C - 1 weights, 2 C mean and 3 C covariance parameters."""
    size = len(fit.weights)
    return -2 * fit.log_likelihood * num_points + (6 * size - 1) * math.log(num_points)


def fit_gmm(frontier_xy, semantic_xy, *, components: int = 4, bic_range=None, min_std: float = 0.2,
            max_points: int = 1024, max_iter: int = 50, reachable_xy=None, seed=0) -> GaussianMixture2D:
    """A full-covariance Gaussian mixture over frontier cells and semantic samples (EM from
    k-means++ seeds, scikit-learn's GaussianMixture iteration: `_em`).

    Args:
        frontier_xy: [F, 2] frontier cell centres, metres.
        semantic_xy: [S, 2] semantic samples, metres.
        components: mixture size (the upper end when bic_range is None).
        bic_range: (lowest, highest) sizes to choose from by BIC, or None for `components`.
        min_std: metres, added to every covariance's diagonal as variance.
        max_points: fit to at most this many points (seeded subset).
        max_iter: EM iterations.
        reachable_xy: [R, 2] reachable cell centres for the uniform case.
        seed: int or numpy Generator (subset, k-means++ seeds).
    See the module docstring for the degenerate cases.
    """
    frontier_xy = _finite_array(frontier_xy, "frontier_xy", (None, 2))
    semantic_xy = _finite_array(semantic_xy, "semantic_xy", (None, 2))
    components = _count(components, "components")
    max_points = _count(max_points, "max_points")
    max_iter = _count(max_iter, "max_iter")
    if not (math.isfinite(min_std) and min_std > 0):
        raise ValueError(f"min_std: expected a positive distance, got {min_std!r}")
    if bic_range is not None:
        lo, hi = (_count(v, "bic_range") for v in bic_range)
        if hi < lo:
            raise ValueError(f"bic_range: expected (lowest, highest) with lowest <= highest, got {list(bic_range)}")
    rng = _rng(seed)
    points = np.concatenate([frontier_xy, semantic_xy]).astype(np.float64)
    if len(points) == 0:
        if reachable_xy is None or len(reachable_xy) == 0:
            raise ValueError("fit_gmm: no frontier cell, no semantic sample and no reachable cell to spread "
                             "targets over (pass reachable_xy)")
        support = _finite_array(reachable_xy, "reachable_xy", (None, 2))
        return GaussianMixture2D(np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2, 2)), support=support,
                                 case="uniform", num_points=0)
    if len(points) > max_points:
        points = points[np.sort(rng.choice(len(points), size=max_points, replace=False))]
    distinct = len(_first_of_equal_rows(points))
    if distinct == 1:
        return GaussianMixture2D(np.ones(1), points[:1].copy(), (min_std**2 * np.eye(2))[None], case="single_point",
                                 num_points=len(points))
    sizes = [components] if bic_range is None else list(range(lo, hi + 1))
    capped = [min(c, distinct) for c in sizes]
    case = "bic" if bic_range is not None else "fit"
    if capped != sizes:
        case = "fewer_points"
    best, best_bic = None, np.inf
    for size in sorted(set(capped)):  # a few mixture sizes, not data
        fit = _fit_mixture(points, size, min_std**2, max_iter, rng)
        score = _bic(fit, len(points)) if len(set(capped)) > 1 else 0.0
        if score < best_bic:
            best, best_bic = fit, score
    return GaussianMixture2D(weights=best.weights, means=best.means, covariances=best.covariances, case=case,
                             num_points=len(points), converged=best.converged)


@dataclass
class TrajectorySamples:
    """Candidate paths cut to the horizon.

    Attributes:
        xy: [T, P, 2] waypoints (T after collapsing duplicates), metres.
        goals: [T, 2] int64 goal cell of each path; targets: [T, 2] its centre (metres).
        drawn: targets drawn from the GMM; duplicates: paths collapsed because their waypoints
            equalled an earlier one's; pulled_back: waypoints pulled back along the path so
            that a chord does not cut a corner through a blocked cell.
    """

    xy: np.ndarray
    goals: np.ndarray
    targets: np.ndarray
    drawn: int
    duplicates: int
    pulled_back: int


def _first_of_equal_rows(rows: np.ndarray) -> np.ndarray:
    """Sorted indices of the first occurrence of each distinct row of rows [N, D]
    (np.unique(rows, axis=0, return_index=True)'s indices, sorted)."""
    if len(rows) == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.lexsort(rows.T[::-1])  # stable: equal rows keep their order
    ordered = rows[order]
    starts = np.ones(len(rows), dtype=bool)
    starts[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    return np.sort(order[starts])


def sample_trajectories(paths: ShortestPaths, gmm: GaussianMixture2D, *, count: int, waypoints: int,
                        spacing: float, seed) -> TrajectorySamples:
    """T targets from the GMM, snapped to the nearest reachable cell; the shortest path to each
    cut to the horizon of `waypoints` waypoints `spacing` metres of arc apart
    (`vista.plan.paths.horizon_waypoints`); duplicate paths collapsed (the first kept).

    Args:
        paths: the Dijkstra result from the robot.
        gmm: the target distribution.
        count: T, targets drawn; waypoints: P; spacing: metres (speed limit x time per waypoint).
        seed: int or numpy Generator.
    """
    count, waypoints = _count(count, "count"), _count(waypoints, "waypoints")
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing: expected a positive distance, got {spacing!r}")
    drawn = gmm.sample(count, _rng(seed))
    goals = paths.snap(drawn)
    # Paths whose horizon ends between the same two cells share every waypoint (the paths come
    # from one shortest-path tree): compute one of each.
    # (np.unique(axis=0) sorts structured rows, slow: the pairs become one int64 key, the
    # waypoint rows a stable lexsort; both keep each row's first occurrence, as unique did.)
    before, after, _ = paths.locate(goals, np.full((count, 1), waypoints * spacing))
    _, first = np.unique(before[:, 0] * paths.predecessors.shape[0] + after[:, 0], return_index=True)
    goals = goals[np.sort(first)]
    xy, pulled = horizon_waypoints(paths, goals, waypoints, spacing)
    keep = _first_of_equal_rows(np.round(xy.reshape(len(xy), -1), 6))
    return TrajectorySamples(xy=xy[keep], goals=goals[keep], targets=paths.top.centres_of(goals[keep]), drawn=count,
                             duplicates=int(count - len(keep)), pulled_back=pulled)


def _wrap(angle):
    return np.remainder(np.asarray(angle) + math.pi, 2 * math.pi) - math.pi


def feasible_headings(xy, start_state, look_at, *, max_yaw_step: float, min_look_distance: float = 0.5) -> np.ndarray:
    """Yaw [T, P] at every waypoint of xy [T, P, 2] (see the module docstring).

    Args:
        xy: [T, P, 2] waypoints after the robot's position.
        start_state: [3] (x, y, psi) of the robot now.
        look_at: [M, 2] points to look at (frontier centroids, GMM means); M may be 0.
        max_yaw_step: radians allowed between consecutive waypoints (max_yaw_rate x period).
        min_look_distance: look-at points closer than this to a waypoint are ignored, metres.
    """
    xy = _finite_array(xy, "xy", (None, None, 2))
    state = _finite_array(start_state, "start_state", (3,))
    look_at = _finite_array(look_at, "look_at", (None, 2))
    if not (math.isfinite(max_yaw_step) and max_yaw_step >= 0):
        raise ValueError(f"max_yaw_step: expected a finite angle >= 0, got {max_yaw_step!r}")
    t, p = xy.shape[:2]
    previous = np.concatenate([np.broadcast_to(state[:2], (t, 1, 2)), xy[:, :-1]], axis=1)
    travel = xy - previous
    moving = np.linalg.norm(travel, axis=-1) > 1e-9
    travel_yaw = np.arctan2(travel[..., 1], travel[..., 0])
    desired = travel_yaw
    has_target = np.zeros((t, p), dtype=bool)
    if len(look_at):
        offset = look_at[None, None] - xy[:, :, None]  # [T, P, M, 2]
        dist = np.linalg.norm(offset, axis=-1)
        dist = np.where(dist >= min_look_distance, dist, np.inf)
        nearest = np.argmin(dist, axis=-1)
        has_target = np.isfinite(np.take_along_axis(dist, nearest[..., None], -1)[..., 0])
        towards = np.take_along_axis(offset, nearest[..., None, None].repeat(2, -1), -2)[..., 0, :]
        desired = np.where(has_target, np.arctan2(towards[..., 1], towards[..., 0]), travel_yaw)
    yaw = np.zeros((t, p))
    current = np.full(t, state[2])
    for k in range(p):  # the yaw-rate recursion runs along the horizon, vectorised over trajectories
        goal = np.where(has_target[:, k] | moving[:, k], desired[:, k], current)
        step = np.clip(_wrap(goal - current), -max_yaw_step, max_yaw_step)
        current = _wrap(current + step)
        yaw[:, k] = current
    return yaw


def full_poses(xy, yaw, z: float, pitch: float, roll: float = 0.0) -> np.ndarray:
    """[T, P, 6] camera poses (x, y, z, roll, pitch, yaw) of waypoints xy [T, P, 2] and yaw [T, P]."""
    xy = _finite_array(xy, "xy", (None, None, 2))
    yaw = _finite_array(yaw, "yaw", xy.shape[:2])
    for name, value in (("z", z), ("pitch", pitch), ("roll", roll)):
        if not math.isfinite(value):
            raise ValueError(f"{name}: expected a finite number, got {value!r}")
    shape = yaw.shape
    return np.stack([xy[..., 0], xy[..., 1], np.full(shape, float(z)), np.full(shape, float(roll)),
                     np.full(shape, float(pitch)), yaw], axis=-1)
