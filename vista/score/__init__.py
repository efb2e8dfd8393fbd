"""VISTA's gain (`render_gains`, `image_gains`, `trajectory_scores`, `PendingViews`; the
kernels are vista_kernels/score.py) and the baseline information metrics behind one `Scorer`
interface (`VistaScorer`, FisherRF, Bayes' Rays, random, uniform).

Public names are loaded on first use, so `import vista.score` stays cheap and free of cycles.
"""

import importlib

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


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'vista.score' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
