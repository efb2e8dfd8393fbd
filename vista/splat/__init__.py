"""Gaussian splatting: model, differentiable Warp renderer, trainer, online mapping.

Public names are loaded on first use, so `import vista.splat` stays cheap and free of cycles.
"""

import importlib

_EXPORTS = {
    "rasterize": "vista.splat.renderer",
    "fisher_diagonal": "vista.splat.renderer",
    "RasterSettings": "vista.splat.renderer",
    "RenderOutput": "vista.splat.inputs",
    "SplatInputs": "vista.splat.inputs",
    "prepare_inputs": "vista.splat.inputs",
    "rasterize_reference": "vista.splat.reference",
    "fisher_diagonal_reference": "vista.splat.reference",
    "GaussianModel": "vista.splat.model",
    "Strategy": "vista.splat.strategy",
    "StrategyConfig": "vista.splat.strategy",
    "Trainer": "vista.splat.trainer",
    "TrainConfig": "vista.splat.trainer",
    "StreamingTrainer": "vista.splat.streaming",
    "StreamingConfig": "vista.splat.streaming",
    "MapSnapshot": "vista.splat.snapshot",
    "FeatureFieldTrainer": "vista.splat.snapshot",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'vista.splat' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
