"""The semantic part of the online map (configs/semantic/default.yaml starts from these defaults):
the field's hash grid and MLP, its trainer, the margin of its box, and the relevance of a query.

    cfg = to_config(SemanticConfig, hydra_cfg.semantic, "semantic")    # vista.config.to_config
    trainer = field_trainer_from_config(cfg, lower, upper, encoder)   
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch

from vista.config import to_config
from vista.semantic.field import FieldConfig, FieldTrainer, TrainerConfig, make_field_trainer
from vista.semantic.relevance import RelevanceConfig

__all__ = ["SemanticConfig", "field_trainer_from_config"]


@dataclass(frozen=True)
class SemanticConfig:
    """field: the hash grid + MLP (FieldConfig); trainer: its training (TrainerConfig);
    bounds_margin: metres added around the scene bounds (or the first grid's box) for the field's
    box; relevance: how a voxel's embedding scores against the query (RelevanceConfig)."""

    field: FieldConfig = dataclasses.field(default_factory=FieldConfig)
    trainer: TrainerConfig = dataclasses.field(default_factory=TrainerConfig)
    bounds_margin: float = 0.5
    relevance: RelevanceConfig = dataclasses.field(default_factory=RelevanceConfig)

    def __post_init__(self) -> None:
        margin = self.bounds_margin
        if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not (math.isfinite(margin)
                                                                                     and margin >= 0):
            raise ValueError(f"bounds_margin: expected a non-negative number of metres, got {margin!r}")


def field_trainer_from_config(
    config, lower, upper, encoder, *, device: str | None = None, seed: int = 0
) -> FieldTrainer:
    """A FieldTrainer from a vista.semantic.SemanticConfig (or a mapping of its fields:
    configs/semantic) over the scene bounds [lower, upper] grown by `bounds_margin`."""
    config = to_config(SemanticConfig, config, "semantic")
    margin = float(config.bounds_margin)
    lower = torch.as_tensor(lower, dtype=torch.float32) - margin
    upper = torch.as_tensor(upper, dtype=torch.float32) + margin
    return make_field_trainer(lower, upper, encoder, config.field, config.trainer, device=device, seed=seed)
