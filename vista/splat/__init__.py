"""Gaussian splatting: model, differentiable Warp renderer, trainer, online mapping.

Public names (`__all__`, each from the module `_EXPORTS` names) are loaded on first use, so
`import vista.splat` stays cheap and free of cycles.
"""

import importlib
from typing import TYPE_CHECKING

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

if TYPE_CHECKING:  # for readers, IDEs and type checkers: where each name comes from
    from vista.splat.inputs import RenderOutput, SplatInputs, prepare_inputs
    from vista.splat.model import GaussianModel
    from vista.splat.reference import fisher_diagonal_reference, rasterize_reference
    from vista.splat.renderer import RasterSettings, fisher_diagonal, rasterize
    from vista.splat.snapshot import FeatureFieldTrainer, MapSnapshot
    from vista.splat.strategy import Strategy, StrategyConfig
    from vista.splat.streaming import StreamingConfig, StreamingTrainer
    from vista.splat.trainer import TrainConfig, Trainer


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'vista.splat' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value  # resolved once
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
