"""What the exploration baselines share: the horizon and planning-camera configs, the top-down
map and Dijkstra every baseline plans on, and the Plan of one goal headed along the velocity.

    top, paths = map_and_paths(inputs, cfg.map, cfg.view)        # vista.plan.top_down_map, shortest_paths
    plan = single_plan(name, inputs, paths, goal_cell, cfg.horizon, lap, top=top)

A goal is a point snapped to the nearest reachable cell (vista.plan.ShortestPaths.snap).
"Heading along the velocity": feasible_headings with no look-at points (direction of travel,
yaw-rate limited from the current yaw; standing still keeps the yaw). A plan that stands still
turns by the yaw-rate limit per waypoint when `turn`, or keeps the yaw.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import numpy as np

from vista.checks import require_ints, require_positive
from vista.plan.common import plan_from_goals, top_down_map
from vista.plan.config import MapConfig, ScoreConfig
from vista.plan.paths import ShortestPaths, shortest_paths
from vista.plan.sampling import full_poses
from vista.plan.types import Candidates, Frontiers, Plan, PlannerInput, TopDownMap

__all__ = ["BaselinePlanner", "HorizonConfig", "Lap", "ViewConfig", "check_input", "map_and_paths", "single_plan"]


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


class BaselinePlanner:
    """The constructor every baseline shares: its config (the class's `config_type`, default
    values when None) checked, `name` from it, then `reset()`."""

    config_type: type

    def __init__(self, config=None):
        self.config = config or self.config_type()
        if not isinstance(self.config, self.config_type):
            raise ValueError(f"config: expected a {self.config_type.__name__}, got {type(self.config).__name__}")
        self.name = self.config.name
        self.reset()

    def reset(self) -> None:
        """Stateless unless a baseline says otherwise."""


class Lap:
    """Wall time per named step of a plan (`timings`, seconds), and the total at `done()`."""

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


def check_input(inputs) -> None:
    if not isinstance(inputs, PlannerInput):
        raise ValueError(f"inputs: expected a PlannerInput, got {type(inputs).__name__}")


def map_and_paths(inputs: PlannerInput, map_cfg: MapConfig, view: ViewConfig) -> tuple[TopDownMap, ShortestPaths]:
    """The shared top-down map (vista.plan.top_down_map, the planning camera's blind cones) and Dijkstra."""
    camera = ScoreConfig(width=view.width, height=view.height, fov_deg=view.fov_deg, far=view.far)
    top = top_down_map(inputs, map_cfg, camera)
    return top, shortest_paths(top, inputs.state[:2], optimistic=map_cfg.optimistic)


def single_plan(name: str, inputs: PlannerInput, paths: ShortestPaths, goal_cell: np.ndarray | None,
                 horizon: HorizonConfig, lap: Lap, *, top: TopDownMap, front: Frontiers | None = None,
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
