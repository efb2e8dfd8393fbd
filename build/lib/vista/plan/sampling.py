"""VISTA-Plan's sampling steps: semantic samples, the target GMM, trajectories and headings.

    d_s = semantic_samples(top, m=64, n=128, seed=rng)
    gmm = fit_gmm(front.xy, d_s, components=4, reachable_xy=top.centres_of(np.argwhere(paths.reachable)))
    trajectories = sample_trajectories(paths, gmm, count=256, waypoints=8, spacing=0.5, seed=rng)
    yaw = feasible_headings(trajectories.xy, state, look_at, max_yaw_step=1.0)
    poses = full_poses(trajectories.xy, yaw, z=1.0, pitch=0.0)       # [T, P, 6]

Every function is vectorised over cells, samples and trajectories; the only Python loops run
over the P waypoints of the horizon (the yaw-rate recursion) and over the few GMM sizes that
BIC compares.

Decisions (GMM, `fit_gmm`):
- The mixture is fitted to the frontier cells and the semantic samples together (paper), at
  most `max_points` of them (a seeded subset when there are more; the EM cost grows with them).
- The EM runs with one BLAS thread (see the comment in fit_gmm).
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

import functools
import math
import warnings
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


@functools.cache
def _blas_threads():
    """A threadpoolctl controller, made once (threadpool_limits rescans the libraries: ~3 ms a call)."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _from_sklearn(model, case: str, num_points: int, converged: bool) -> GaussianMixture2D:
    return GaussianMixture2D(weights=np.asarray(model.weights_, dtype=np.float64),
                             means=np.asarray(model.means_, dtype=np.float64),
                             covariances=np.asarray(model.covariances_, dtype=np.float64),
                             case=case, num_points=num_points, converged=converged)


def fit_gmm(frontier_xy, semantic_xy, *, components: int = 4, bic_range=None, min_std: float = 0.2,
            max_points: int = 1024, max_iter: int = 50, reachable_xy=None, seed=0) -> GaussianMixture2D:
    """scikit-learn GaussianMixture (full covariances) over frontier cells and semantic samples.

    Args:
        frontier_xy: [F, 2] frontier cell centres, metres.
        semantic_xy: [S, 2] semantic samples, metres.
        components: mixture size (the upper end when bic_range is None).
        bic_range: (lowest, highest) sizes to choose from by BIC, or None for `components`.
        min_std: metres, added to every covariance's diagonal as variance.
        max_points: fit to at most this many points (seeded subset).
        max_iter: EM iterations.
        reachable_xy: [R, 2] reachable cell centres for the uniform case.
        seed: int or numpy Generator (subset, k-means++ initialisation).
    See the module docstring for the degenerate cases.
    """
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import GaussianMixture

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
    points = np.concatenate([frontier_xy, semantic_xy])
    if len(points) == 0:
        if reachable_xy is None or len(reachable_xy) == 0:
            raise ValueError("fit_gmm: no frontier cell, no semantic sample and no reachable cell to spread "
                             "targets over (pass reachable_xy)")
        support = _finite_array(reachable_xy, "reachable_xy", (None, 2))
        return GaussianMixture2D(np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2, 2)), support=support,
                                 case="uniform", num_points=0)
    if len(points) > max_points:
        points = points[np.sort(rng.choice(len(points), size=max_points, replace=False))]
    distinct = np.unique(points, axis=0)
    if len(distinct) == 1:
        return GaussianMixture2D(np.ones(1), distinct.copy(), (min_std**2 * np.eye(2))[None], case="single_point",
                                 num_points=len(points))
    sizes = [components] if bic_range is None else list(range(lo, hi + 1))
    capped = [min(c, len(distinct)) for c in sizes]
    case = "bic" if bic_range is not None else "fit"
    if capped != sizes:
        case = "fewer_points"
    best, best_bic, converged = None, np.inf, True
    random_state = int(rng.integers(0, 2**31 - 1))
    for size in sorted(set(capped)):  # a few mixture sizes, not data
        model = GaussianMixture(n_components=size, covariance_type="full", reg_covar=min_std**2, max_iter=max_iter,
                                init_params="k-means++", random_state=random_state)
        # 2D points and 2 x 2 covariances: BLAS threads only add synchronisation (on 2 busy
        # cores one fit took 0.48 s with OpenBLAS's 2 threads against 0.02 s with one).
        with warnings.catch_warnings(record=True) as caught, _blas_threads().limit(limits=1, user_api="blas"):
            warnings.simplefilter("always", ConvergenceWarning)
            model.fit(points)
        ok = not any(issubclass(w.category, ConvergenceWarning) for w in caught)
        score = model.bic(points) if len(set(capped)) > 1 else 0.0
        if score < best_bic:
            best, best_bic, converged = model, score, ok
    return _from_sklearn(best, case, len(points), converged)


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
    before, after, _ = paths.locate(goals, np.full((count, 1), waypoints * spacing))
    _, first = np.unique(np.stack([before[:, 0], after[:, 0]], 1), axis=0, return_index=True)
    goals = goals[np.sort(first)]
    xy, pulled = horizon_waypoints(paths, goals, waypoints, spacing)
    _, first = np.unique(np.round(xy.reshape(len(xy), -1), 6), axis=0, return_index=True)
    keep = np.sort(first)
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
