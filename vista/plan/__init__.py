"""VISTA-Plan and the exploration baselines behind one `Planner` protocol; target detection.

    from vista.plan import Planner, PlannerInput
    plan = planner.plan(PlannerInput(state, voxel_map, robot, replan_index=i, time=t))
    plan.poses, plan.times                            # [P, 6], [P]

The interface (PlannerInput, Plan, TopDownMap, Frontiers, ...) is in vista/plan/types.py.
"""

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

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNOBSERVED",
    "Candidates",
    "Detection",
    "Frontiers",
    "GaussianMixture2D",
    "Plan",
    "Planner",
    "PlannerInput",
    "TopDownMap",
]
