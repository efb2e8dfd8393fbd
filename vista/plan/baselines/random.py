"""Random baseline: to a uniformly drawn reachable cell, replaced when reached (or unreachable).

    planner = RandomPlanner(RandomPlannerConfig(seed=0))
    planner.reset()  # a new episode: a new goal stream

Goals come from one Generator per episode, seeded by (seed, 0x4A); new goals are at least
`min_goal_distance` along the path when any such cell exists.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vista.checks import require_ints, require_non_negative, require_positive
from vista.plan.baselines.base import BaselinePlanner, HorizonConfig, Lap, ViewConfig, check_input, map_and_paths, single_plan
from vista.plan.config import MapConfig
from vista.plan.types import Plan, PlannerInput

__all__ = ["RandomPlanner", "RandomPlannerConfig"]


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



class RandomPlanner(BaselinePlanner):
    """A random reachable goal, replaced when reached (module docstring)."""

    config_type = RandomPlannerConfig

    def reset(self) -> None:
        self.goal: np.ndarray | None = None
        self.rng = np.random.default_rng([self.config.seed, 0x4A])

    def plan(self, inputs: PlannerInput) -> Plan:
        check_input(inputs)
        cfg = self.config
        lap = Lap()
        top, paths = map_and_paths(inputs, cfg.map, cfg.view)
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
        return single_plan(self.name, inputs, paths, goal_cell, cfg.horizon, lap, top=top,
                            counters={"goals_drawn": drawn})
