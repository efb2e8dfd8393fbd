"""The exploration baselines of the object search, behind the `vista.plan.Planner` protocol.

    planner = SemanticPlanner(SemanticPlannerConfig())  # also RTGuidePlanner, FrontierPlanner, RandomPlanner
    planner.reset()                                     # a new episode
    plan = planner.plan(PlannerInput(state, voxel_map, robot, replan_index=i, time=t, snapshot=snap))

Every baseline sees what VISTA-Plan sees (the same VoxelMap with the query's relevance, the robot's
limits, the same flattening rules, search mask and Dijkstra: vista.plan.top_down_map /
shortest_paths) and returns a Plan of `waypoints` poses `period` seconds apart along a
collision-free path (vista.plan.plan_from_goals; RT-GuIDE scores its sampled candidates itself).
One module per planner, each with its config:

- `rtguide` (rtguide.py): the paper's reimplementation of RT-GuIDE (Tao et al. 2024), the change
  of each Gaussian's mean between map updates as its uncertainty.
- `semantic` (semantic.py, greedy): to the occupied voxel of highest relevance.
- `frontier` (frontier.py, Yamauchi 1997): to the nearest frontier by path length.
- `random` (random.py): to a uniformly drawn reachable cell, replaced when reached.

What they share (configs of the horizon and planning camera, map and paths, the Plan of one goal
headed along the velocity) is in base.py.
"""

from vista.plan.baselines.base import HorizonConfig, ViewConfig
from vista.plan.baselines.frontier import FrontierPlanner, FrontierPlannerConfig, nearest_frontier_goal
from vista.plan.baselines.random import RandomPlanner, RandomPlannerConfig
from vista.plan.baselines.rtguide import RTGuideConfig, RTGuidePlanner, visible_counts
from vista.plan.baselines.semantic import SemanticPlanner, SemanticPlannerConfig, most_relevant_goal

__all__ = ["FrontierPlanner", "FrontierPlannerConfig", "HorizonConfig", "RTGuideConfig",
           "RTGuidePlanner", "RandomPlanner", "RandomPlannerConfig", "SemanticPlanner", "SemanticPlannerConfig",
           "ViewConfig", "most_relevant_goal", "nearest_frontier_goal", "visible_counts"]
