"""Open-vocabulary semantics: image / text encoders, the semantic field, relevance.

- Encoders (vista.semantic.encoders: one module per encoder and a name registry):
  `image_encoder(name, **options)` with names "label-text" (offline, default) and "clip";
  `text_encoder(name, **options)` with "minilm" and "clip". `ImageEncoder.encode(rgb [B, H, W, 3], frame) -> [B, h, w, l]` and
  `TextEncoder.encode(texts) -> [n, l]`, both L2-normalised.
- Field (vista.semantic.field): `SemanticField` (hash grid over Warp kernels + MLP) and
  `FieldTrainer`, the splat's FeatureFieldTrainer.
- Relevance (vista.semantic.relevance): `relevance(features, query, negatives, mode=)`,
  `encode_query`, `voxel_relevance` (per-voxel relevance into a VoxelMap).
"""

from vista.semantic.encoders import (
    ImageEncoder,
    LabelTextEncoder,
    MiniLMTextEncoder,
    TextEncoder,
    encoders_from_config,
    image_encoder,
    text_encoder,
)
from vista.semantic.config import SemanticConfig, field_trainer_from_config
from vista.semantic.field import (
    FieldConfig,
    FieldTrainer,
    SemanticField,
    TrainerConfig,
    make_field_trainer,
)
from vista.semantic.hashgrid import HashGridEncoding, HashGridLayout, encode_hashgrid, encode_hashgrid_torch
from vista.semantic.relevance import (
    CANONICAL_NEGATIVES,
    Query,
    RelevanceConfig,
    encode_query,
    relevance,
    voxel_relevance,
    voxel_relevance_from_points,
)

__all__ = [
    "CANONICAL_NEGATIVES",
    "FieldConfig",
    "FieldTrainer",
    "HashGridEncoding",
    "HashGridLayout",
    "ImageEncoder",
    "LabelTextEncoder",
    "MiniLMTextEncoder",
    "Query",
    "RelevanceConfig",
    "SemanticConfig",
    "SemanticField",
    "TextEncoder",
    "TrainerConfig",
    "encode_hashgrid",
    "encode_hashgrid_torch",
    "encode_query",
    "encoders_from_config",
    "field_trainer_from_config",
    "image_encoder",
    "make_field_trainer",
    "relevance",
    "text_encoder",
    "voxel_relevance",
    "voxel_relevance_from_points",
]
