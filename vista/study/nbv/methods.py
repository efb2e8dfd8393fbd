"""The NBV study's built-in methods, each a `_target_` of configs/method/<name>.yaml.

Every target is called as target(context, **parameters) and returns a `vista.score.Scorer`
(see `vista.study.methods`). `NBVContext` adds the simulated scene's box to the generic context.
A method's parameters are the fields of its dataclass (`VistaMethod`, `FisherRFMethod`,
`BayesRaysMethod`, `UniformMethod`; `random` has none): the schema its YAML starts from
(schema/nbv_<name>), converted by vista.config.to_config (bad input names `method.<name>.<key>`).
Where a field is a scorer's keyword, its default is the scorer's own (read from its signature),
so the library's value is written once; the YAMLs change only sizes.
A new method is one module with such a callable (or a Scorer whose __init__ takes the context
first) and one YAML:

    # configs/method/toy.yaml
    toy:
      _target_: my_lab.toy.ToyScorer
      weight: 0.5

Random streams: each method draws from its own Generator seeded by [seed, stream] (random: 7919,
VISTA's tie order: 104729), apart from the training noise, so adding or removing a method never
changes another method's numbers. `vista-batch` (configs/method/vista-batch.yaml: this `vista`
target with batch_aware) draws VISTA's tie order from its own Generator on the same stream, so
the two differ only by the batch rule (and at k = 1 pick alike).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Literal

import torch

from vista.config import to_config
from vista.score.bayesrays import BayesRaysScorer
from vista.score.fisherrf import FisherRFScorer
from vista.score.simple import RandomScorer, UniformScorer
from vista.score.vista_gain import VistaScorer
from vista.study.methods import MethodContext

RANDOM_STREAM = 7919
TIE_STREAM = 104729


@dataclass(frozen=True)
class NBVContext(MethodContext):
    """MethodContext plus `scene_bounds`: ([3], [3]) world box of a simulated scene, else None."""

    scene_bounds: tuple | None = None


def _library(scorer, keyword: str):
    """The default of `scorer`'s keyword argument `keyword`: the library's value, written there only."""
    return inspect.signature(scorer).parameters[keyword].default


@dataclass(frozen=True)
class VistaMethod:
    """Parameters of the `vista` target (configs/method/vista.yaml and vista-batch.yaml).

    Attributes:
        resolution, min_opacity, tie_break, batch_aware: VistaScorer's (the longest side of the
            grid box in voxels; the point cloud's opacity threshold; "random" (seeded) or
            "index" (lowest pool index) among equal gains; the batch-aware gain).
        scene_bounds: on simulated scenes the grid spans the scene's box, as a robot's map does
            (rays that leave the grid gain 0, so a grid fitted to the splat would call the
            never-seen parts of a room worthless); real datasets have no known box and use the splat's.
        greedy: integrate each pick as a training camera and rescore (`GreedyBatch`), k times.
            `batch_aware` is the other batch rule (each pick counts as seen where its rays stop
            before the next is scored); the two exclude each other.
    """

    resolution: int = _library(VistaScorer, "resolution")
    min_opacity: float = _library(VistaScorer, "min_opacity")
    tie_break: Literal["random", "index"] = _library(VistaScorer, "tie_break")
    scene_bounds: bool = True
    greedy: bool = False
    batch_aware: bool = _library(VistaScorer, "batch_aware")

    def __post_init__(self) -> None:
        if self.greedy and self.batch_aware:
            raise ValueError("greedy and batch_aware are two batch rules; set at most one of them true")


@dataclass(frozen=True)
class FisherRFMethod:
    """Parameters of the `fisherrf` target: FisherRFScorer's `params` (the Gaussian parameters
    whose Fisher diagonal counts) and `damping`."""

    params: tuple[str, ...] = _library(FisherRFScorer, "params")
    damping: float = _library(FisherRFScorer, "damping")


@dataclass(frozen=True)
class BayesRaysMethod:
    """Parameters of the `bayesrays` target: BayesRaysScorer's `lod` (2^lod grid cells per axis)."""

    lod: int = _library(BayesRaysScorer, "lod")


@dataclass(frozen=True)
class UniformMethod:
    """Parameters of the `uniform` target: UniformScorer's `angle_weight`."""

    angle_weight: float = _library(UniformScorer, "angle_weight")


def vista(context: NBVContext, **parameters):
    """VISTA's gain G_I (`vista.score.VistaScorer`) with `VistaMethod`'s parameters."""
    config = to_config(VistaMethod, parameters, f"method.{context.name}")
    bounds = context.scene_bounds if config.scene_bounds else None
    made = VistaScorer(resolution=config.resolution, min_opacity=config.min_opacity, batch_aware=config.batch_aware,
                       bounds=bounds, tie_break=config.tie_break, seed=context.generator(TIE_STREAM),
                       device=context.device)
    return GreedyBatch(made) if config.greedy else made


def fisherrf(context: NBVContext, **parameters):
    """FisherRF's expected information gain (`vista.score.FisherRFScorer`) with `FisherRFMethod`'s parameters."""
    config = to_config(FisherRFMethod, parameters, f"method.{context.name}")
    return FisherRFScorer(params=config.params, damping=config.damping)


def bayesrays(context: NBVContext, **parameters):
    """Bayes' Rays' spatial uncertainty (`vista.score.BayesRaysScorer`) with `BayesRaysMethod`'s parameters."""
    config = to_config(BayesRaysMethod, parameters, f"method.{context.name}")
    return BayesRaysScorer(lod=config.lod)


def random(context: NBVContext):
    """Uniformly random picks from the trial's own random stream."""
    return RandomScorer(context.generator(RANDOM_STREAM))


def uniform(context: NBVContext, **parameters):
    """Farthest-point coverage of camera positions and directions (`vista.score.UniformScorer`)."""
    config = to_config(UniformMethod, parameters, f"method.{context.name}")
    return UniformScorer(angle_weight=config.angle_weight)


class GreedyBatch:
    """Batch selection for a scorer of the training cameras' coverage (VISTA): pick the best
    candidate, treat it as a training camera (its rays carve the map like a training view's,
    no image needed), rescore, k times. Without it top-k tends to pick near-duplicates."""

    def __init__(self, scorer):
        self.scorer = scorer
        self.name = scorer.name

    def __getattr__(self, name):
        if name == "scorer":  # not yet set (copy / unpickling): no recursion through __getattr__
            raise AttributeError(name)
        return getattr(self.scorer, name)

    def select(self, state, candidates, k: int) -> list[int]:
        from vista.score.base import ScoringState, top_k

        if k > len(candidates):
            raise ValueError(f"k: asked for {k} views from a pool of {len(candidates)}")
        picked: list[int] = []
        for _ in range(k):
            train = state.train.with_poses(torch.cat([state.train.c2w, candidates.c2w[picked]]))
            scores = self.scorer.score(ScoringState(state.model, train, state.train_frames, state.extras), candidates).double().cpu()
            if not picked:
                self.scorer.last_scores = scores
            if picked:
                scores[picked] = -torch.inf
            picked.append(top_k(scores, 1, self.scorer.tie_break)[0])
        return picked
