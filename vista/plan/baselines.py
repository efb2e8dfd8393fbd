"""The exploration baselines of the object search, behind the `vista.plan.Planner` protocol.

    planner = SemanticPlanner(SemanticPlannerConfig())  # also RTGuidePlanner, FrontierPlanner, RandomPlanner
    planner.reset()                                     # a new episode
    plan = planner.plan(PlannerInput(state, voxel_map, robot, replan_index=i, time=t, snapshot=snap))

Every baseline sees what VISTA-Plan sees (the same VoxelMap with the query's relevance, the robot's
limits, the same flattening rules, search mask and Dijkstra: vista.plan.top_down_map /
shortest_paths) and returns a Plan of `waypoints` poses `period` seconds apart along a
collision-free path (vista.plan.plan_from_goals; RT-GuIDE scores its sampled candidates itself).

- `rtguide` (the paper's reimplementation of RT-GuIDE, Tao et al. 2024): the uncertainty of a
  Gaussian is the magnitude of the change of its mean between consecutive map updates; the
  high-change ones (above mean + k std of the changes, k = 0.5) seed the GMM that targets are
  drawn from; trajectories (sampled and headed as VISTA-Plan does) are scored by
  sum over waypoints of (high-uncertainty Gaussians in view) - lambda (low-uncertainty ones,
  below mean - k std), a Gaussian being in view when its mean projects inside the waypoint
  camera's image within `far` and no map surface lies in front of it (the VoxelMap's rendered
  depth at its pixel plus one voxel diagonal).
- `semantic` (greedy): to the occupied voxel of highest relevance (the splat's points as
  registered in the map), heading along the velocity.
- `frontier` (Yamauchi 1997): to the nearest frontier by path length, heading along the velocity.
- `random`: to a uniformly drawn reachable cell, replaced when reached (or unreachable).

Decisions:
- Gaussians carry no identity through densification (clones, splits and prunes renumber them),
  so RT-GuIDE's change of a Gaussian is its distance to the nearest mean of the previous update
  (scipy cKDTree); a change below `still` metres counts as unchanged, and an unchanged Gaussian
  keeps its previous value (RT-GuIDE's rule). At the first update there is no previous map:
  every change is 0, no Gaussian is high or low, the GMM is uniform over the reachable cells and
  all scores tie (the first candidate in the seeded sample order wins).
- A goal is a point snapped to the nearest reachable cell (vista.plan.ShortestPaths.snap).
  Greedy semantic keeps going to the best voxel even when it stands there (the baseline has no
  exploration: that is its failure mode, which the paper's hard map shows). Frontier skips
  frontiers whose goal lies within `visited_radius` of a position the robot has visited (it went
  there and the frontier stayed, e.g. behind a wall) and frontiers nearer than
  `min_goal_distance`; without any frontier left it turns on the spot. Random draws its goals
  from a Generator seeded by (seed, 0x4A), reset per episode.
- "Heading along the velocity": feasible_headings with no look-at points (direction of travel,
  yaw-rate limited from the current yaw; standing still keeps the yaw). A plan that stands still
  turns by the yaw-rate limit per waypoint instead (frontier without frontiers), or keeps the
  yaw (semantic at its goal).
- Randomness: RT-GuIDE seeds its draws by (seed, replan index) as VISTA-Plan does; random has one
  goal stream per episode; semantic and frontier draw nothing.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np
import torch

from vista.checks import require_ints, require_non_negative, require_positive
from vista.geometry import invert_rigid, pose6_to_c2w
from vista.plan.common import plan_from_goals, top_down_map
from vista.plan.config import FrontierConfig, GMMConfig, MapConfig, ScoreConfig, from_dict
from vista.plan.paths import ShortestPaths, shortest_paths
from vista.plan.sampling import feasible_headings, fit_gmm, full_poses, sample_trajectories
from vista.plan.topdown import frontiers
from vista.plan.types import Candidates, Frontiers, Plan, PlannerInput, TopDownMap
from vista.sim.render import intrinsics_from_fov

__all__ = ["FrontierPlanner", "FrontierPlannerConfig", "HorizonConfig", "RTGuideConfig",
           "RTGuidePlanner", "RandomPlanner", "RandomPlannerConfig", "SemanticPlanner", "SemanticPlannerConfig",
           "ViewConfig", "most_relevant_goal", "nearest_frontier_goal", "visible_counts"]


# ---------------------------------------------------------------------------------- configs


@dataclass(frozen=True)
class HorizonConfig:
    """waypoints: P poses per plan, `period` seconds apart (spacing = max_speed x period)."""

    waypoints: int = 8
    period: float = 1.0

    def __post_init__(self) -> None:
        require_ints(self, 1, "waypoints")
        require_positive(self, "period")


@dataclass(frozen=True)
class ViewConfig:
    """The planning camera (as VISTA-Plan's scoring camera): its blind cone for flattening and,
    for RT-GuIDE, the view of each waypoint (width x height pixels, horizontal fov, far m)."""

    width: int = 64
    height: int = 48
    fov_deg: float = 70.0
    far: float = 6.0

    def __post_init__(self) -> None:
        require_ints(self, 1, "width", "height")
        if not 0 < self.fov_deg < 180:
            raise ValueError(f"fov_deg: expected a value in (0, 180), got {self.fov_deg!r}")
        require_positive(self, "far")


@dataclass(frozen=True)
class SemanticPlannerConfig:
    name: str = "semantic"
    seed: int = 0
    map: MapConfig = field(default_factory=MapConfig)
    horizon: HorizonConfig = field(default_factory=HorizonConfig)
    view: ViewConfig = field(default_factory=ViewConfig)

    def __post_init__(self) -> None:
        require_ints(self, 0, "seed")

    @classmethod
    def from_dict(cls, values):
        return from_dict(cls, values, "semantic")


@dataclass(frozen=True)
class FrontierPlannerConfig:
    """min_goal_distance: frontiers whose goal is nearer (path length, m) are skipped;
    visited_radius: and those whose goal lies within this distance of a visited position."""

    name: str = "frontier"
    seed: int = 0
    map: MapConfig = field(default_factory=MapConfig)
    horizon: HorizonConfig = field(default_factory=HorizonConfig)
    view: ViewConfig = field(default_factory=ViewConfig)
    frontiers: FrontierConfig = field(default_factory=FrontierConfig)
    min_goal_distance: float = 0.5
    visited_radius: float = 0.3

    def __post_init__(self) -> None:
        require_ints(self, 0, "seed")
        require_non_negative(self, "min_goal_distance", "visited_radius")

    @classmethod
    def from_dict(cls, values):
        return from_dict(cls, values, "frontier")


@dataclass(frozen=True)
class RandomPlannerConfig:
    """goal_tolerance: a goal within this distance of the robot counts as reached (m);
    min_goal_distance: new goals are at least this far along the path (when any such cell exists)."""

    name: str = "random"
    seed: int = 0
    map: MapConfig = field(default_factory=MapConfig)
    horizon: HorizonConfig = field(default_factory=HorizonConfig)
    view: ViewConfig = field(default_factory=ViewConfig)
    goal_tolerance: float = 0.3
    min_goal_distance: float = 1.0

    def __post_init__(self) -> None:
        require_ints(self, 0, "seed")
        require_positive(self, "goal_tolerance")
        require_non_negative(self, "min_goal_distance")

    @classmethod
    def from_dict(cls, values):
        return from_dict(cls, values, "random")


@dataclass(frozen=True)
class RTGuideConfig:
    """count: T targets drawn from the GMM; k: high / low = mean +- k std of the changes;
    lam: weight of the low-uncertainty count; still: changes below it (m) count as unchanged;
    max_gaussians: at most this many high / low Gaussians are counted (a seeded subset)."""

    name: str = "rtguide"
    seed: int = 0
    map: MapConfig = field(default_factory=MapConfig)
    horizon: HorizonConfig = field(default_factory=HorizonConfig)
    view: ViewConfig = field(default_factory=ViewConfig)
    frontiers: FrontierConfig = field(default_factory=FrontierConfig)
    gmm: GMMConfig = field(default_factory=GMMConfig)
    count: int = 256
    k: float = 0.5
    lam: float = 1.0
    still: float = 1e-4
    max_gaussians: int = 20000
    min_look_distance: float = 0.5
    camera_chunk: int = 64

    def __post_init__(self) -> None:
        require_ints(self, 0, "seed")
        require_ints(self, 1, "count", "max_gaussians", "camera_chunk")
        require_non_negative(self, "k", "lam", "still", "min_look_distance")

    @classmethod
    def from_dict(cls, values):
        return from_dict(cls, values, "rtguide")


# ---------------------------------------------------------------------------------- shared steps


class _Lap:
    def __init__(self) -> None:
        self.timings: dict[str, float] = {}
        self.begin = self.clock = _time.perf_counter()

    def __call__(self, name: str) -> None:
        now = _time.perf_counter()
        self.timings[name] = now - self.clock
        self.clock = now

    def done(self) -> dict[str, float]:
        self.timings["total"] = _time.perf_counter() - self.begin
        return self.timings


def _check_input(inputs) -> None:
    if not isinstance(inputs, PlannerInput):
        raise ValueError(f"inputs: expected a PlannerInput, got {type(inputs).__name__}")


def _map_and_paths(inputs: PlannerInput, map_cfg: MapConfig, view: ViewConfig) -> tuple[TopDownMap, ShortestPaths]:
    """The shared top-down map (vista.plan.top_down_map, the planning camera's blind cones) and Dijkstra."""
    camera = ScoreConfig(width=view.width, height=view.height, fov_deg=view.fov_deg, far=view.far)
    top = top_down_map(inputs, map_cfg, camera)
    return top, shortest_paths(top, inputs.state[:2], optimistic=map_cfg.optimistic)


def _single_plan(name: str, inputs: PlannerInput, paths: ShortestPaths, goal_cell: np.ndarray | None,
                 horizon: HorizonConfig, lap: _Lap, *, top: TopDownMap, front: Frontiers | None = None,
                 turn: bool = False, counters: dict | None = None) -> Plan:
    """The Plan of one goal, headed along the velocity (vista.plan.plan_from_goals); without a
    goal the robot stands still, turning at its yaw-rate limit when `turn`."""
    if goal_cell is not None:
        plan = plan_from_goals(inputs, paths, goal_cell[None], name=name, waypoints=horizon.waypoints,
                               period=horizon.period, top=top, frontiers=front, counters=dict(counters or {}),
                               timings=lap.timings)
        lap("waypoints")
        lap.done()
        return plan
    p = horizon.waypoints
    xy = np.broadcast_to(inputs.state[:2], (1, p, 2)).copy()
    yaw = np.full((1, p), inputs.state[2])
    if turn:  # counter-clockwise at the yaw-rate limit
        yaw = inputs.state[2] + inputs.robot.max_yaw_rate * horizon.period * np.arange(1, p + 1)[None]
        yaw = np.remainder(yaw + math.pi, 2 * math.pi) - math.pi
    poses = full_poses(xy, yaw, inputs.camera_height, inputs.camera_pitch)
    lap("waypoints")
    candidates = Candidates(xy=xy, yaw=yaw, poses=poses, scores=np.zeros(1), targets=inputs.state[None, :2].copy())
    times = inputs.time + horizon.period * np.arange(1, p + 1, dtype=np.float64)
    counts = {"waypoints_pulled_back": 0, "start_escaped": int(paths.escaped), **(counters or {})}
    return Plan(poses=poses[0].copy(), times=times, candidates=candidates, best=0, planner=name,
                replan_index=inputs.replan_index, top=top, frontiers=front, path_xy=inputs.state[None, :2].copy(),
                timings=lap.done(), counters=counts)


# ---------------------------------------------------------------------------------- goals


def most_relevant_goal(voxel_map, paths: ShortestPaths) -> np.ndarray | None:
    """[2] the reachable cell nearest to the occupied voxel of highest relevance (the first of
    equal ones in the map's order), or None when no voxel has a positive relevance."""
    relevance = voxel_map.relevance
    if relevance.numel() == 0 or float(relevance.max()) <= 0:
        return None
    best = int(torch.argmax(relevance))
    point = voxel_map.voxel_centers()[best, :2].cpu().numpy().astype(np.float64)
    return paths.snap(point[None])[0]


def nearest_frontier_goal(paths: ShortestPaths, front: Frontiers, *, min_goal_distance: float = 0.0,
                          visited_xy=None, visited_radius: float = 0.0) -> tuple[np.ndarray | None, int]:
    """(goal cell [2] or None, frontier cells skipped): every frontier cell snapped to its nearest
    reachable cell; cells whose goal is nearer than `min_goal_distance` (path length) or within
    `visited_radius` of a visited position are skipped; the goal of least path length wins."""
    if front.count == 0:
        return None, 0
    goals = paths.snap(front.xy)  # [F, 2]
    distance = paths.distance[goals[:, 0], goals[:, 1]]
    ok = distance >= min_goal_distance
    if visited_xy is not None and len(visited_xy) and visited_radius > 0:
        from scipy.spatial import cKDTree

        nearest, _ = cKDTree(np.asarray(visited_xy, dtype=np.float64)).query(
            paths.top.centres_of(goals), k=1, distance_upper_bound=visited_radius)
        ok &= ~np.isfinite(nearest)
    if not ok.any():
        return None, int(len(ok))
    index = np.flatnonzero(ok)[int(np.argmin(distance[ok]))]
    return goals[index], int((~ok).sum())


# ---------------------------------------------------------------------------------- semantic


class SemanticPlanner:
    """Greedy semantic baseline (module docstring)."""

    def __init__(self, config: SemanticPlannerConfig | None = None):
        self.config = config or SemanticPlannerConfig()
        if not isinstance(self.config, SemanticPlannerConfig):
            raise ValueError(f"config: expected a SemanticPlannerConfig, got {type(self.config).__name__}")
        self.name = self.config.name

    def reset(self) -> None:
        """Stateless."""

    def plan(self, inputs: PlannerInput) -> Plan:
        _check_input(inputs)
        cfg = self.config
        lap = _Lap()
        top, paths = _map_and_paths(inputs, cfg.map, cfg.view)
        lap("map")
        goal = most_relevant_goal(inputs.voxel_map, paths)
        counters = {"no_relevant_point": int(goal is None)}
        lap("goal")
        return _single_plan(self.name, inputs, paths, goal, cfg.horizon, lap, top=top, counters=counters)


# ---------------------------------------------------------------------------------- frontier


class FrontierPlanner:
    """Nearest-frontier baseline (Yamauchi 1997; module docstring)."""

    def __init__(self, config: FrontierPlannerConfig | None = None):
        self.config = config or FrontierPlannerConfig()
        if not isinstance(self.config, FrontierPlannerConfig):
            raise ValueError(f"config: expected a FrontierPlannerConfig, got {type(self.config).__name__}")
        self.name = self.config.name

    def reset(self) -> None:
        """Stateless (the visited positions come with every PlannerInput)."""

    def plan(self, inputs: PlannerInput) -> Plan:
        _check_input(inputs)
        cfg = self.config
        lap = _Lap()
        top, paths = _map_and_paths(inputs, cfg.map, cfg.view)
        front = frontiers(top, cfg.frontiers.min_cluster_size)
        lap("map")
        goal, skipped = nearest_frontier_goal(paths, front, min_goal_distance=cfg.min_goal_distance,
                                              visited_xy=inputs.visited_xy, visited_radius=cfg.visited_radius)
        counters = {"frontier_cells": front.count, "frontiers_skipped": skipped}
        lap("goal")
        return _single_plan(self.name, inputs, paths, goal, cfg.horizon, lap, top=top, front=front, turn=goal is None,
                            counters=counters)


# ---------------------------------------------------------------------------------- random


class RandomPlanner:
    """A random reachable goal, replaced when reached (module docstring)."""

    def __init__(self, config: RandomPlannerConfig | None = None):
        self.config = config or RandomPlannerConfig()
        if not isinstance(self.config, RandomPlannerConfig):
            raise ValueError(f"config: expected a RandomPlannerConfig, got {type(self.config).__name__}")
        self.name = self.config.name
        self.reset()

    def reset(self) -> None:
        self.goal: np.ndarray | None = None
        self.rng = np.random.default_rng([self.config.seed, 0x4A])

    def plan(self, inputs: PlannerInput) -> Plan:
        _check_input(inputs)
        cfg = self.config
        lap = _Lap()
        top, paths = _map_and_paths(inputs, cfg.map, cfg.view)
        lap("map")
        drawn = 0
        goal_cell = None
        if self.goal is not None:
            goal_cell, inside = top.to_cell(self.goal[None])
            goal_cell = goal_cell[0]
            reached = float(np.linalg.norm(self.goal - inputs.state[:2])) <= cfg.goal_tolerance
            if reached or not inside[0] or not paths.reachable[goal_cell[0], goal_cell[1]]:
                goal_cell = None
        if goal_cell is None:
            reachable = np.argwhere(paths.reachable)
            far = reachable[paths.distance[reachable[:, 0], reachable[:, 1]] >= cfg.min_goal_distance]
            pool = far if len(far) else reachable
            goal_cell = pool[int(self.rng.integers(len(pool)))]
            self.goal = top.centres_of(goal_cell[None])[0]
            drawn = 1
        lap("goal")
        return _single_plan(self.name, inputs, paths, goal_cell, cfg.horizon, lap, top=top,
                            counters={"goals_drawn": drawn})


# ---------------------------------------------------------------------------------- RT-GuIDE


def visible_counts(voxel_map, poses: np.ndarray, points: torch.Tensor, weights: torch.Tensor, view: ViewConfig,
                   chunk: int = 64) -> torch.Tensor:
    """[C] sum of `weights` [G] over the points [G, 3] in view of each camera pose [C, 6]
    (inside the image within `far`, not behind the VoxelMap's rendered surface; see the module
    docstring), vectorised over cameras (in chunks) and points."""
    device = voxel_map.device
    K = intrinsics_from_fov(view.fov_deg, view.width, view.height).to(device)
    c2w = pose6_to_c2w(torch.as_tensor(poses, dtype=torch.float32, device=device).reshape(-1, 6))
    total = torch.zeros(c2w.shape[0], device=device)
    if points.shape[0] == 0:
        return total
    margin = math.sqrt(3.0) * voxel_map.voxel_size
    for start in range(0, c2w.shape[0], chunk):  # bounded [chunk, G] blocks
        block = c2w[start:start + chunk]
        render = voxel_map.render(K, block, view.width, view.height, far=view.far)
        w2c = invert_rigid(block)
        cam = torch.einsum("cij,gj->cgi", w2c[:, :3, :3], points) + w2c[:, None, :3, 3]  # [c, G, 3]
        z = cam[..., 2]
        safe = torch.where(z > 1e-6, z, torch.ones_like(z))
        u = K[0, 0] * cam[..., 0] / safe + K[0, 2]
        v = K[1, 1] * cam[..., 1] / safe + K[1, 2]
        distance = cam.norm(dim=-1)
        inside = (z > 1e-6) & (u >= 0) & (u < view.width) & (v >= 0) & (v < view.height) & (distance <= view.far)
        col = u.clamp(0, view.width - 1).long()
        row = v.clamp(0, view.height - 1).long()
        flat = (row * view.width + col)
        depth = torch.gather(render.depth.reshape(block.shape[0], -1), 1, flat)
        stopped = torch.gather(render.classes.reshape(block.shape[0], -1).long(), 1, flat) >= 0
        in_front = ~stopped | (distance <= depth + margin)
        total[start:start + chunk] = ((inside & in_front).float() * weights[None]).sum(1)
    return total


class RTGuidePlanner:
    """The paper's RT-GuIDE baseline (module docstring). Keeps the previous map update's means."""

    def __init__(self, config: RTGuideConfig | None = None):
        self.config = config or RTGuideConfig()
        if not isinstance(self.config, RTGuideConfig):
            raise ValueError(f"config: expected an RTGuideConfig, got {type(self.config).__name__}")
        self.name = self.config.name
        self.reset()

    def reset(self) -> None:
        self._previous: np.ndarray | None = None  # [M', 3] means of the last update
        self._uncertainty: np.ndarray | None = None  # [M'] their last values

    def uncertainty(self, means: np.ndarray) -> np.ndarray:
        """[M] change of every mean since the previous call (module docstring); updates the state."""
        from scipy.spatial import cKDTree

        means = np.asarray(means, dtype=np.float64).reshape(-1, 3)
        if self._previous is None or len(self._previous) == 0:
            values = np.zeros(len(means))
        else:
            distance, nearest = cKDTree(self._previous).query(means, k=1)
            values = np.where(distance < self.config.still, self._uncertainty[nearest], distance)
        self._previous, self._uncertainty = means.copy(), values.copy()
        return values

    def plan(self, inputs: PlannerInput) -> Plan:
        _check_input(inputs)
        if inputs.snapshot is None:
            raise ValueError("inputs.snapshot: RT-GuIDE needs the splat's MapSnapshot (its Gaussian means)")
        cfg = self.config
        lap = _Lap()
        rng = np.random.default_rng([cfg.seed, inputs.replan_index])
        vmap = inputs.voxel_map
        top, paths = _map_and_paths(inputs, cfg.map, cfg.view)
        front = frontiers(top, cfg.frontiers.min_cluster_size)
        lap("map")
        means = inputs.snapshot.means.detach().cpu().numpy().astype(np.float64)
        change = self.uncertainty(means)
        mean, std = float(change.mean()) if len(change) else 0.0, float(change.std()) if len(change) else 0.0
        high = change > mean + cfg.k * std
        low = change < mean - cfg.k * std
        lap("uncertainty")
        reachable_xy = top.centres_of(np.argwhere(paths.reachable))
        gmm = fit_gmm(np.zeros((0, 2)), means[high, :2], components=cfg.gmm.components, bic_range=cfg.gmm.bic_range,
                      min_std=cfg.gmm.min_std, max_points=cfg.gmm.max_points, max_iter=cfg.gmm.max_iter,
                      reachable_xy=reachable_xy, seed=rng)
        lap("gmm")
        period = cfg.horizon.period
        robot = inputs.robot
        samples = sample_trajectories(paths, gmm, count=cfg.count, waypoints=cfg.horizon.waypoints,
                                      spacing=robot.max_speed * period, seed=rng)
        yaw = feasible_headings(samples.xy, inputs.state, gmm.means, max_yaw_step=robot.max_yaw_rate * period,
                                min_look_distance=cfg.min_look_distance)
        poses = full_poses(samples.xy, yaw, inputs.camera_height, inputs.camera_pitch)
        lap("sample_trajectories")
        counted = np.flatnonzero(high | low)
        if len(counted) > cfg.max_gaussians:
            counted = np.sort(rng.choice(counted, size=cfg.max_gaussians, replace=False))
        points = torch.as_tensor(means[counted], dtype=torch.float32, device=vmap.device)
        weights = torch.as_tensor(np.where(high[counted], 1.0, -cfg.lam), dtype=torch.float32, device=vmap.device)
        per_pose = visible_counts(vmap, poses, points, weights, cfg.view, cfg.camera_chunk)
        scores = per_pose.reshape(poses.shape[0], poses.shape[1]).sum(1).cpu().numpy().astype(np.float64)
        lap("score")
        best = int(np.argmax(scores))
        candidates = Candidates(xy=samples.xy, yaw=yaw, poses=poses, scores=scores, targets=samples.targets)
        times = inputs.time + period * np.arange(1, cfg.horizon.waypoints + 1, dtype=np.float64)
        counters = {"high_gaussians": int(high.sum()), "low_gaussians": int(low.sum()),
                    "gaussians_subsampled": int((high | low).sum() - len(counted)),
                    "duplicates_collapsed": samples.duplicates, "waypoints_pulled_back": samples.pulled_back,
                    "start_escaped": int(paths.escaped), "gmm_not_converged": int(not gmm.converged)}
        return Plan(poses=poses[best].copy(), times=times, candidates=candidates, best=best, planner=self.name,
                    replan_index=inputs.replan_index, top=top, frontiers=front, gmm=gmm,
                    path_xy=paths.path_xy(samples.goals[best]), timings=lap.done(), counters=counters)
