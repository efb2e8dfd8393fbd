"""What every planner of the exploration study shares: the same top-down map from a
PlannerInput, and a Plan from goal cells (horizon cut, headings, poses, times).

    top = top_down_map(inputs, cfg.map, cfg.score)          # flatten with the shared rules
    paths = shortest_paths(top, inputs.state[:2])
    goal = paths.snap(nearest_frontier[None])                # a baseline's choice of goal(s)
    plan = plan_from_goals(inputs, paths, goal, name="frontier", waypoints=8, period=1.0)

`plan_from_goals` heads along the direction of travel when no look-at points are given (the
greedy semantic and nearest-frontier baselines' rule), rate-limited like VISTA's headings; with
`scores` the best goal is chosen (ties: the first), else the first.
"""

from __future__ import annotations

import numpy as np

from vista.plan.config import MapConfig, ScoreConfig
from vista.plan.paths import ShortestPaths, horizon_waypoints
from vista.plan.sampling import feasible_headings, full_poses
from vista.plan.topdown import BlindSpot, flatten
from vista.plan.types import Candidates, Plan, PlannerInput, TopDownMap

__all__ = ["plan_from_goals", "top_down_map"]


def top_down_map(inputs: PlannerInput, config: MapConfig | None = None, camera: ScoreConfig | None = None) -> TopDownMap:
    """The flattened map of `inputs` with the shared rules: the robot's current and visited
    positions are known free, and (config.blind_spot) the blind cones of a camera with the
    field of view of `camera` at the robot's camera height and pitch."""
    config = config or MapConfig()
    camera = camera or ScoreConfig()
    state = inputs.state
    visited = state[None, :2] if inputs.visited_xy is None else np.concatenate([inputs.visited_xy, state[None, :2]])
    blind = None
    if config.blind_spot:
        blind = BlindSpot.of_camera(state[:2], inputs.camera_height, inputs.camera_pitch, camera.fov_deg,
                                    camera.width, camera.height)
    return flatten(inputs.voxel_map, config.z_band, inputs.robot.radius, visited_xy=visited, blind_spot=blind)


def plan_from_goals(inputs: PlannerInput, paths: ShortestPaths, goals, *, name: str, waypoints: int, period: float,
                    look_at=None, scores=None, min_look_distance: float = 0.5, **fields) -> Plan:
    """A Plan whose candidates are the paths to goals [T, 2] (cells) cut to the horizon.

    Args:
        inputs: the planner input (state, robot limits and camera).
        paths: shortest_paths from the robot on the planner's map.
        goals: [T, 2] int goal cells (reachable).
        name: the planner's name; waypoints: P; period: seconds between waypoints.
        look_at: [M, 2] points the camera turns to (None: along the direction of travel).
        scores: [T] the planner's score per goal (None: zeros, the first goal is chosen).
        fields: other Plan fields (top, frontiers, gmm, c, counters).
    """
    goals = np.asarray(goals, dtype=np.int64).reshape(-1, 2)
    if len(goals) == 0:
        raise ValueError("goals: expected at least one goal cell")
    robot = inputs.robot
    xy, pulled = horizon_waypoints(paths, goals, waypoints, robot.max_speed * period)
    yaw = feasible_headings(xy, inputs.state, np.zeros((0, 2)) if look_at is None else look_at,
                            max_yaw_step=robot.max_yaw_rate * period, min_look_distance=min_look_distance)
    poses = full_poses(xy, yaw, inputs.camera_height, inputs.camera_pitch)
    scores = np.zeros(len(goals)) if scores is None else np.asarray(scores, dtype=np.float64).reshape(len(goals))
    best = int(np.argmax(scores))
    counters = {"waypoints_pulled_back": pulled, "start_escaped": int(paths.escaped), **fields.pop("counters", {})}
    return Plan(poses=poses[best].copy(), times=inputs.time + period * np.arange(1, waypoints + 1, dtype=np.float64),
                candidates=Candidates(xy=xy, yaw=yaw, poses=poses, scores=scores, targets=paths.top.centres_of(goals)),
                best=best, planner=name, replan_index=inputs.replan_index, path_xy=paths.path_xy(goals[best]),
                counters=counters, **fields)
