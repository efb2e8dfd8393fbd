"""The search methods as Hydra `_target_`s: `target(context, **parameters) -> Planner`.

    # configs/explore/method/semantic.yaml
    semantic:
      _target_: vista.explore.methods.semantic
      horizon: {waypoints: 8, period: 1.0}

`python -m experiments.explore 'method=[vista,semantic]'` runs those two; a new method is one
module with a planner (the vista.plan.Planner protocol) plus one YAML whose `_target_` builds it
from a `MethodContext` and its parameters. The context's seed is the planner's seed unless the
parameters give one, so every episode seed draws its own samples.
"""

from __future__ import annotations

from dataclasses import dataclass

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

__all__ = ["MethodContext", "build_method", "frontier", "random", "rtguide", "semantic", "vista"]


@dataclass(frozen=True)
class MethodContext:
    """What a method may know at construction: its name (its key in `method`), the episode's
    seed and device (the shape of vista.study.methods.MethodContext)."""

    name: str
    seed: int
    device: str


def _values(context: MethodContext, params: dict) -> dict:
    if not isinstance(context, MethodContext):
        raise ValueError(f"context: expected a MethodContext, got {type(context).__name__}")
    values = dict(params)
    values.setdefault("name", context.name)
    values.setdefault("seed", int(context.seed))
    return values


def vista(context: MethodContext, **params) -> VistaPlanner:
    """VISTA-Plan; params: the fields of configs/plan/vista.yaml (VistaPlannerConfig)."""
    return VistaPlanner(VistaPlannerConfig.from_dict(_values(context, params)))


def rtguide(context: MethodContext, **params) -> RTGuidePlanner:
    return RTGuidePlanner(RTGuideConfig.from_dict(_values(context, params)))


def semantic(context: MethodContext, **params) -> SemanticPlanner:
    return SemanticPlanner(SemanticPlannerConfig.from_dict(_values(context, params)))


def frontier(context: MethodContext, **params) -> FrontierPlanner:
    return FrontierPlanner(FrontierPlannerConfig.from_dict(_values(context, params)))


def random(context: MethodContext, **params) -> RandomPlanner:
    return RandomPlanner(RandomPlannerConfig.from_dict(_values(context, params)))


def build_method(name: str, config, context: MethodContext):
    """Instantiate one method of the `method` node: config._target_(context, **parameters)."""
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    if not OmegaConf.is_config(config):
        config = OmegaConf.create(config)
    if "_target_" not in config:
        raise ValueError(f"method.{name}: expected a config with a _target_ (configs/explore/method/{name}.yaml)")
    try:
        return instantiate(config, context, _convert_="all")
    except InstantiationException as error:
        raise ValueError(f"method.{name}: could not build {config.get('_target_')!r}: {error}") from error
