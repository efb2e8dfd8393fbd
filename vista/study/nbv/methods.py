"""The NBV study's built-in methods, each a `_target_` of configs/method/<name>.yaml.

Every target is called as target(context, **parameters) and returns a `vista.score.Scorer`
(see `vista.study.methods`). `NBVContext` adds the simulated scene's box to the generic context.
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

from dataclasses import dataclass

import torch

from vista.study.methods import MethodContext

RANDOM_STREAM = 7919
TIE_STREAM = 104729


@dataclass(frozen=True)
class NBVContext(MethodContext):
    """MethodContext plus `scene_bounds`: ([3], [3]) world box of a simulated scene, else None."""

    scene_bounds: tuple | None = None


def vista(context: NBVContext, *, scene_bounds: bool = True, greedy: bool = False, tie_break: str = "random", **scorer):
    """VISTA's gain G_I (`vista.score.VistaScorer`; `scorer` are its keyword parameters).

    scene_bounds: on simulated scenes the grid spans the scene's box, as a robot's map does
        (rays that leave the grid gain 0, so a grid fitted to the splat would call the never-seen
        parts of a room worthless); real datasets have no known box and use the splat's.
    greedy: integrate each pick as a training camera and rescore (`GreedyBatch`), k times.
    tie_break: "random" (seeded, the default) or "index" (lowest pool index).
    `scorer["batch_aware"]` (configs/method/vista-batch.yaml) is the other batch rule: each pick
    counts as seen where its rays stop before the next is scored; the two exclude each other.
    """
    from vista.score.vista_gain import VistaScorer

    if greedy and scorer.get("batch_aware"):
        raise ValueError(f"method.{context.name}: greedy and batch_aware are two batch rules; set at most one of them true")
    bounds = context.scene_bounds if scene_bounds else None
    made = VistaScorer(**scorer, bounds=bounds, tie_break=tie_break, seed=context.generator(TIE_STREAM), device=context.device)
    return GreedyBatch(made) if greedy else made


def fisherrf(context: NBVContext, **parameters):
    """FisherRF's expected information gain (`vista.score.FisherRFScorer` keyword parameters)."""
    from vista.score.fisherrf import FisherRFScorer

    return FisherRFScorer(**parameters)


def bayesrays(context: NBVContext, **parameters):
    """Bayes' Rays' spatial uncertainty (`vista.score.BayesRaysScorer` keyword parameters)."""
    from vista.score.bayesrays import BayesRaysScorer

    return BayesRaysScorer(**parameters)


def random(context: NBVContext):
    """Uniformly random picks from the trial's own random stream."""
    from vista.score.simple import RandomScorer

    return RandomScorer(context.generator(RANDOM_STREAM))


def uniform(context: NBVContext, **parameters):
    """Farthest-point coverage of camera positions and directions (`vista.score.UniformScorer`)."""
    from vista.score.simple import UniformScorer

    return UniformScorer(**parameters)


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
