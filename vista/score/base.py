"""The Scorer interface: every next-best-view metric (VISTA and the baselines) implements it.

Candidates and training cameras are `vista.cameras.Cameras` (one pinhole model per batch).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from vista.cameras import Cameras


@dataclass
class ScoringState:
    """What a scorer may look at: the current splat and the cameras it was trained from.

    Attributes:
        model: the GaussianModel (vista.splat) being trained.
        train: the training cameras so far.
        train_frames: the training PosedFrames (images, for methods that need them).
        extras: method-specific cached state (e.g. a VoxelMap), keyed by name.
    """

    model: Any
    train: Cameras
    train_frames: list = field(default_factory=list)
    extras: dict = field(default_factory=dict)


class Scorer(ABC):
    """Scores candidate cameras; higher means more informative.

    `select` picks k candidates: top-k of `score` by default; methods with a greedy batch rule
    (FisherRF) override it. Ties break towards the lower index, or in a seeded random order when
    `tie_break` holds a numpy Generator (VISTA, whose G_I saturates at 1 for every candidate that
    sees only unobserved space: the lower index would mean pool order, i.e. neighbouring frames).
    Either way a selection is a function of the seed. `select` leaves the candidates' scores (of
    its first greedy step) in `last_scores` for diagnostics.
    """

    name: str = "scorer"
    tie_break: np.random.Generator | None = None
    last_scores: torch.Tensor | None = None

    @abstractmethod
    def score(self, state: ScoringState, candidates: Cameras) -> torch.Tensor:
        """Return [B] scores for the candidate cameras."""

    def select(self, state: ScoringState, candidates: Cameras, k: int) -> list[int]:
        if k > len(candidates):
            raise ValueError(f"k: asked for {k} views from a pool of {len(candidates)}")
        scores = self.score(state, candidates).detach().double().cpu()
        self.last_scores = scores
        return top_k(scores, k, self.tie_break)


def top_k(scores: torch.Tensor, k: int, tie_break: np.random.Generator | None = None) -> list[int]:
    """Indices of the k highest of [B] scores (-inf never wins over a finite score); equal scores
    in index order, or in the order of one permutation drawn from `tie_break`."""
    values = scores.detach().double().cpu().numpy()
    rank = np.arange(len(values)) if tie_break is None else tie_break.permutation(len(values))
    return [int(i) for i in np.lexsort((rank, -values))[:k]]
