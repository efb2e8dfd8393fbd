"""The search methods as Hydra `_target_`s: `target(context, **parameters) -> Planner`.

    # configs/explore/method/semantic.yaml
    semantic:
      _target_: vista.explore.methods.semantic
      horizon: {waypoints: 8, period: 1.0}

`python -m experiments.explore 'method=[vista,semantic]'` runs those two; a new method is one
module with a planner (the vista.plan.Planner protocol) plus one YAML whose `_target_` builds it
from a vista.study.methods.MethodContext and its parameters (vista.study.methods.build_method).
The context's seed is the planner's seed unless the parameters give one (the YAMLs pass the
run's `seed`), so every episode seed draws its own samples.
"""

from __future__ import annotations

from vista.config import to_config
from vista.plan import VistaPlanner, VistaPlannerConfig
from vista.plan.baselines import (
    FrontierPlanner,
    FrontierPlannerConfig,
    RandomPlanner,
    RandomPlannerConfig,
    RTGuideConfig,
    RTGuidePlanner,
    SemanticPlanner,
    SemanticPlannerConfig,
)
from vista.study.methods import MethodContext

__all__ = ["frontier", "random", "rtguide", "semantic", "vista"]


def _values(context: MethodContext, params: dict) -> dict:
    if not isinstance(context, MethodContext):
        raise ValueError(f"context: expected a MethodContext, got {type(context).__name__}")
    values = dict(params)
    values.setdefault("name", context.name)
    values.setdefault("seed", int(context.seed))
    return values


def vista(context: MethodContext, **params) -> VistaPlanner:
    """VISTA-Plan; params: the fields of configs/plan/vista.yaml (VistaPlannerConfig)."""
    return VistaPlanner(to_config(VistaPlannerConfig, _values(context, params), f"method.{context.name}"))


def rtguide(context: MethodContext, **params) -> RTGuidePlanner:
    return RTGuidePlanner(to_config(RTGuideConfig, _values(context, params), f"method.{context.name}"))


def semantic(context: MethodContext, **params) -> SemanticPlanner:
    return SemanticPlanner(to_config(SemanticPlannerConfig, _values(context, params), f"method.{context.name}"))


def frontier(context: MethodContext, **params) -> FrontierPlanner:
    return FrontierPlanner(to_config(FrontierPlannerConfig, _values(context, params), f"method.{context.name}"))


def random(context: MethodContext, **params) -> RandomPlanner:
    return RandomPlanner(to_config(RandomPlannerConfig, _values(context, params), f"method.{context.name}"))
