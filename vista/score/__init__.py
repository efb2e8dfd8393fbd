"""VISTA's gain and the baseline information metrics behind one `Scorer` interface."""

from vista.score.base import CameraBatch, Scorer, ScoringState

__all__ = ["CameraBatch", "Scorer", "ScoringState"]
