"""VISTA-Plan and the exploration baselines behind one `Planner` protocol; target detection.

    from vista.plan import PlannerInput, VistaPlanner, VistaPlannerConfig, confirmed, detect_targets
    planner = VistaPlanner(VistaPlannerConfig())       # the defaults of configs/plan/vista.yaml
    plan = planner.plan(PlannerInput(state, voxel_map, robot, replan_index=i, time=t))
    plan.poses, plan.times                                  # [P, 6], [P]
    found = [d for d in detect_targets(voxel_map, threshold=0.5) if confirmed(d, planner.config.detect)]

The interface (Planner, PlannerInput, Plan, TopDownMap, Frontiers, ...) is in vista/plan/types.py;
the steps of Algorithm 1 are library functions that baselines reuse: flatten / frontiers
(topdown.py), shortest_paths / horizon_waypoints / segments_clear (paths.py), semantic_samples /
fit_gmm / sample_trajectories / feasible_headings / full_poses (sampling.py); a baseline builds
its map with top_down_map and its Plan with plan_from_goals (common.py). docs/plan.md has the
decisions.
"""

from vista.plan.common import plan_from_goals, top_down_map
from vista.plan.config import DetectConfig, VistaPlannerConfig
from vista.plan.detect import CONFIRM_RULES, confirmed, detect_targets, failed_rules, rule_shortfalls
from vista.plan.paths import ShortestPaths, grid_graph, horizon_waypoints, segments_clear, shortest_paths
from vista.plan.sampling import (
    TrajectorySamples,
    feasible_headings,
    fit_gmm,
    full_poses,
    sample_trajectories,
    semantic_samples,
)
from vista.plan.topdown import BlindSpot, band_voxels, flatten, footprint_mask, frontiers
from vista.plan.types import (
    FREE,
    OCCUPIED,
    UNOBSERVED,
    Candidates,
    Detection,
    Frontiers,
    GaussianMixture2D,
    Plan,
    Planner,
    PlannerInput,
    TopDownMap,
)
from vista.plan.vista_plan import VistaPlanner, geometric_weight

__all__ = [
    "CONFIRM_RULES",
    "FREE",
    "OCCUPIED",
    "UNOBSERVED",
    "BlindSpot",
    "Candidates",
    "DetectConfig",
    "Detection",
    "Frontiers",
    "GaussianMixture2D",
    "Plan",
    "Planner",
    "PlannerInput",
    "ShortestPaths",
    "TopDownMap",
    "TrajectorySamples",
    "VistaPlanner",
    "VistaPlannerConfig",
    "band_voxels",
    "confirmed",
    "detect_targets",
    "failed_rules",
    "feasible_headings",
    "fit_gmm",
    "flatten",
    "footprint_mask",
    "frontiers",
    "full_poses",
    "geometric_weight",
    "grid_graph",
    "horizon_waypoints",
    "plan_from_goals",
    "rule_shortfalls",
    "sample_trajectories",
    "segments_clear",
    "semantic_samples",
    "shortest_paths",
    "top_down_map",
]
