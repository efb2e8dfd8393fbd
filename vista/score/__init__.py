"""VISTA's gain (`render_gains`, `image_gains`, `trajectory_scores`, `PendingViews`; the
kernels are vista_kernels/score.py) and the baseline information metrics behind one `Scorer`
interface (`VistaScorer`, FisherRF, Bayes' Rays, random, uniform).

Public names (`__all__`, each from the module `_EXPORTS` names) are loaded on first use, so
`import vista.score` stays cheap and free of cycles.
"""

import importlib
from typing import TYPE_CHECKING

_EXPORTS = {
    "GainImages": "vista.score.gain",
    "PendingViews": "vista.score.pending",
    "Scorer": "vista.score.base",
    "ScoringState": "vista.score.base",
    "VistaScorer": "vista.score.vista_gain",
    "image_gains": "vista.score.gain",
    "render_gains": "vista.score.gain",
    "trajectory_scores": "vista.score.gain",
    "FisherRFScorer": "vista.score.fisherrf",
    "BayesRaysScorer": "vista.score.bayesrays",
    "RandomScorer": "vista.score.simple",
    "UniformScorer": "vista.score.simple",
}

__all__ = sorted(_EXPORTS)

if TYPE_CHECKING:  # for readers, IDEs and type checkers: where each name comes from
    from vista.score.base import Scorer, ScoringState
    from vista.score.bayesrays import BayesRaysScorer
    from vista.score.fisherrf import FisherRFScorer
    from vista.score.gain import GainImages, image_gains, render_gains, trajectory_scores
    from vista.score.pending import PendingViews
    from vista.score.simple import RandomScorer, UniformScorer
    from vista.score.vista_gain import VistaScorer

def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'vista.score' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value  # resolved once
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
