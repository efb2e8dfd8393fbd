"""Greedy semantic baseline: to the occupied voxel of highest relevance (the splat's points as
registered in the map), heading along the velocity.

    planner = SemanticPlanner(SemanticPlannerConfig())
    plan = planner.plan(PlannerInput(state, voxel_map, robot, replan_index=i, time=t))

It keeps going to the best voxel even when it stands there (the baseline has no exploration:
that is its failure mode, which the paper's hard map shows); at its goal it keeps its yaw. It
draws nothing at random.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from vista.checks import require_ints
from vista.plan.baselines.base import BaselinePlanner, HorizonConfig, Lap, ViewConfig, check_input, map_and_paths, single_plan
from vista.plan.config import MapConfig
from vista.plan.paths import ShortestPaths
from vista.plan.types import Plan, PlannerInput

__all__ = ["SemanticPlanner", "SemanticPlannerConfig", "most_relevant_goal"]


@dataclass(frozen=True)
class SemanticPlannerConfig:
    name: str = "semantic"
    seed: int = 0
    map: MapConfig = field(default_factory=MapConfig)
    horizon: HorizonConfig = field(default_factory=HorizonConfig)
    view: ViewConfig = field(default_factory=ViewConfig)

    def __post_init__(self) -> None:
        require_ints(self, 0, "seed")



def most_relevant_goal(voxel_map, paths: ShortestPaths) -> np.ndarray | None:
    """[2] the reachable cell nearest to the occupied voxel of highest relevance (the first of
    equal ones in the map's order), or None when no voxel has a positive relevance."""
    relevance = voxel_map.relevance
    if relevance.numel() == 0 or float(relevance.max()) <= 0:
        return None
    best = int(torch.argmax(relevance))
    point = voxel_map.voxel_centers()[best, :2].cpu().numpy().astype(np.float64)
    return paths.snap(point[None])[0]


class SemanticPlanner(BaselinePlanner):
    """Greedy semantic baseline (module docstring)."""

    config_type = SemanticPlannerConfig

    def plan(self, inputs: PlannerInput) -> Plan:
        check_input(inputs)
        cfg = self.config
        lap = Lap()
        top, paths = map_and_paths(inputs, cfg.map, cfg.view)
        lap("map")
        goal = most_relevant_goal(inputs.voxel_map, paths)
        counters = {"no_relevant_point": int(goal is None)}
        lap("goal")
        return single_plan(self.name, inputs, paths, goal, cfg.horizon, lap, top=top, counters=counters)
