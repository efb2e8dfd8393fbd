# Semantic field f: R^3 -> R^l (hash grid + MLP) trained jointly with the splat, and relevance.
# Every parameter and its default is a field of vista.semantic.SemanticConfig: `field`
# (FieldConfig), `trainer` (TrainerConfig), `bounds_margin` (metres around the scene bounds) and
# `relevance` (RelevanceConfig: lerf | cosine, temperature, the canonical negatives). l comes
# from the encoder (configs/encoder). This file starts from them; studies change what they need.
defaults:
  - /schema/semantic@_here_
  - _self_
