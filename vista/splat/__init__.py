"""Gaussian splatting: model, differentiable Warp renderer, trainer, online mapping."""

from vista.splat.snapshot import FeatureFieldTrainer, MapSnapshot

__all__ = ["FeatureFieldTrainer", "MapSnapshot"]
