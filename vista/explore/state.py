"""What changes during an episode (`EpisodeState`, its schedule `EpisodeClock`) and what it
reports at the end (`EpisodeResult`).

    episode = Episode(scene, "find the ladder", planner, config, seed=0)
    state = episode.step()             # EpisodeState after one step of sim.dt
    state.pose, state.t, state.voxel_map, state.plan, state.mapper.gaussians
    result = episode.run()             # the remaining steps, then the EpisodeResult

The Episode (vista.explore.episode) holds what is fixed for the episode (scene, query, method,
config, robot model, budget); the state holds everything a step changes, so a notebook or a
robot's own loop can inspect it between steps. Times are seconds on the robot's clock since the
episode's start; poses are planar [x, y, yaw] (world frame, metres and radians).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from vista.online import MapUpdate, OnlineMapper
    from vista.plan.types import Plan
    from vista.robot.interface import RobotState

__all__ = ["FAILURES", "EpisodeClock", "EpisodeResult", "EpisodeState"]

# Why an episode fails (EpisodeResult.failure; None on success).
FAILURES = ("timeout", "collision", "wrong_detection")


@dataclass
class EpisodeClock:
    """The episode's schedule on the robot's clock (seconds since the start).

    Attributes:
        t: the current time (the clock sums float steps; rounded to 1e-9 s).
        next_frame: when the camera renders next (every 1 / sim.camera_rate s).
        next_replan: when the map is rebuilt next (every sim.replan_period s).
        next_chunk: when the initialisation turn's next heading set point is sent.
        chunk: heading set points of the initialisation turn sent so far.
        owed: training steps owed (sim.train_steps_per_second per second of t; the fraction
            carries over).
        trained_until: the time up to which training was owed.
        skipped: training steps dropped because a wall-clock robot's computation fell behind.
        replan_index: planner calls so far (VISTA-Plan's c decays with it).
    """

    t: float = 0.0
    next_frame: float = 0.0
    next_replan: float = 0.0
    next_chunk: float = 0.0
    chunk: int = 0
    owed: float = 0.0
    trained_until: float = 0.0
    skipped: int = 0
    replan_index: int = 0


@dataclass
class EpisodeState:
    """Everything an episode's step changes.

    Attributes:
        robot: the robot's last measured vista.robot RobotState (its clock, pose, collisions).
        mapper: the episode's vista.online OnlineMapper: the splat, the semantic field, the frames.
        clock: the schedule (EpisodeClock).
        start: [3] the planar start state [x, y, yaw].
        clock0: the robot's clock (s) at the start.
        update: the latest vista.online MapUpdate (voxel_map, snapshot), None before the first.
        plan: the last vista.plan Plan sent to the robot, None before the first.
        trajectory: [[t, x, y, yaw]] at every step, from the start.
        visited: [2] positions where the robot moved more than 1 mm (the planners' visited_xy).
        path_length: metres travelled (sum of the steps).
        detections: every detection record of every map update (vista.explore.episode).
        replans: one record per map update (time, timings, map diagnostics, plan summary).
        errors: the planner errors ("t=... s: message"), the robot held after each.
        found: the confirmed detection that ended the episode, None while searching.
        failure: None, or one of FAILURES once the episode failed.
        end_time: when the episode ended (s), None while it runs.
        collided: the last step collided.
        spent: wall seconds by stage (render, train, map, detect, plan, robot).
        wall_seconds: wall seconds spent inside the episode's start and steps.
    """

    robot: RobotState
    mapper: OnlineMapper
    clock: EpisodeClock
    start: np.ndarray
    clock0: float
    update: MapUpdate | None = None
    plan: Plan | None = None
    trajectory: list = field(default_factory=list)
    visited: list = field(default_factory=list)
    path_length: float = 0.0
    detections: list = field(default_factory=list)
    replans: list = field(default_factory=list)
    errors: list = field(default_factory=list)
    found: dict | None = None
    failure: str | None = None
    end_time: float | None = None
    collided: bool = False
    spent: dict = field(default_factory=lambda: dict.fromkeys(("render", "train", "map", "detect", "plan", "robot"),
                                                               0.0))
    wall_seconds: float = 0.0

    @property
    def t(self) -> float:
        """The current time (s since the start)."""
        return self.clock.t

    @property
    def pose(self) -> np.ndarray:
        """[3] the robot's planar state [x, y, yaw] as last measured."""
        return self.robot.planar

    @property
    def voxel_map(self):
        """The latest VoxelMap (None before the first map update)."""
        return None if self.update is None else self.update.voxel_map


@dataclass
class EpisodeResult:
    """Everything an episode reports (field meanings: the episode schema of
    vista.study.explore.results, EPISODE_SCHEMA)."""

    method: str
    params: dict
    scene: dict
    query: str
    target: str
    seed: int
    device: str
    success: bool
    failure: str | None
    ttr: float | None
    end_time: float
    spl: float
    path_length: float
    shortest_path: float | None
    target_instances: int
    found: dict | None
    detections: list[dict]
    replans: list[dict]
    planner_errors: list[str]
    collisions: int
    frames: int
    train_steps: int
    gaussians: int
    init_time: float
    budget: float
    wall_seconds: float
    wall_breakdown: dict
    real_time_factor: float | None
    target_room_entry: float | None
    min_target_distance: float | None
    trajectory: dict
    robot: str
    config: dict
    notes: list[str] = field(default_factory=list)
    trace: dict | None = None
    episode: str = ""

    def to_dict(self) -> dict:
        record = json.loads(json.dumps(dataclasses.asdict(self)))
        record["episode"] = self.episode or self.method
        record["complete"] = True
        return record
