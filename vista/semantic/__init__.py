"""Open-vocabulary semantics: image / text encoders, the semantic field, relevance."""
