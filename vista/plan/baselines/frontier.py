"""Nearest-frontier baseline (Yamauchi 1997): to the nearest frontier by path length, heading
along the velocity.

    planner = FrontierPlanner(FrontierPlannerConfig(min_goal_distance=0.5, visited_radius=0.3))

Every frontier cell is snapped to its nearest reachable cell; it skips frontiers whose goal
lies within `visited_radius` of a position the robot has visited (it went there and the
frontier stayed, e.g. behind a wall) and those nearer than `min_goal_distance`; without any
frontier left it turns on the spot at its yaw-rate limit. It draws nothing at random.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vista.checks import require_ints, require_non_negative
from vista.plan.baselines.base import BaselinePlanner, HorizonConfig, Lap, ViewConfig, check_input, map_and_paths, single_plan
from vista.plan.config import FrontierConfig, MapConfig
from vista.plan.paths import ShortestPaths
from vista.plan.topdown import frontiers
from vista.plan.types import Frontiers, Plan, PlannerInput

__all__ = ["FrontierPlanner", "FrontierPlannerConfig", "nearest_frontier_goal"]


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


class FrontierPlanner(BaselinePlanner):
    """Nearest-frontier baseline (Yamauchi 1997; module docstring)."""

    config_type = FrontierPlannerConfig

    def plan(self, inputs: PlannerInput) -> Plan:
        check_input(inputs)
        cfg = self.config
        lap = Lap()
        top, paths = map_and_paths(inputs, cfg.map, cfg.view)
        front = frontiers(top, cfg.frontiers.min_cluster_size)
        lap("map")
        goal, skipped = nearest_frontier_goal(paths, front, min_goal_distance=cfg.min_goal_distance,
                                              visited_xy=inputs.visited_xy, visited_radius=cfg.visited_radius)
        counters = {"frontier_cells": front.count, "frontiers_skipped": skipped}
        lap("goal")
        return single_plan(self.name, inputs, paths, goal, cfg.horizon, lap, top=top, front=front, turn=goal is None,
                            counters=counters)
