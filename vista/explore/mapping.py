"""The episode's online map: vista.online's OnlineMapper built from an EpisodeConfig and a scene.

    mapper = episode_mapper(scene, config, "find the ladder", target="ladder", device="cpu", seed=0)

The semantic field's box is the scene's bounds (grown by `semantic.bounds_margin`: the robot's
operating area); the first grid is centred on the scene's start; the encoders are
`config.encoder`, their text side read from `config.text_cache` when one is given. The oracle
rungs of `config.perception` get the target class's label id from the scene's LabelTable and
need no encoder.
"""

from __future__ import annotations

import numpy as np

from vista.explore.config import EpisodeConfig
from vista.online import OnlineMapper
from vista.semantic import encoders_from_config

__all__ = ["episode_encoders", "episode_mapper"]


def episode_encoders(config: EpisodeConfig, labels, device: str):
    """The (image, text) encoder pair of an episode: `config.encoder`, its text side read from
    `config.text_cache` when one is given (vista.explore.text_cache)."""
    if config.text_cache is None:
        return encoders_from_config(config.encoder, labels=labels, device=device)
    from vista.explore.text_cache import CachedTextEncoder
    from vista.semantic import LabelTextEncoder

    options = dict(config.encoder)
    name, text = options.pop("name"), options.pop("text", None)
    if name != "label-text":
        raise ValueError(f"text_cache: only the label-text encoder embeds fixed texts that a cache can hold; "
                         f"encoder.name is {name!r}")
    cached = CachedTextEncoder(config.text_cache, device=device)
    if text is not None and text != cached.model:
        raise ValueError(f"text_cache: {config.text_cache} holds {cached.model!r} embeddings, encoder.text is {text!r}")
    return LabelTextEncoder(labels, text_encoder=cached, device=device, **options), cached


def episode_mapper(scene, config: EpisodeConfig, query: str, *, target: str, device: str, seed: int,
                   encoders=None) -> OnlineMapper:
    """The OnlineMapper of one episode (module docstring).

    Args:
        scene: the vista.sim Scene (labels, bounds, start).
        config: the episode's configuration (`map`, `streaming`, `semantic`, `perception`).
        query: the search query as text.
        target: the class whose instances count as success (the oracle rungs' relevance).
        device, seed: as OnlineMapper.
        encoders: an (image, text) pair to reuse (e.g. across episodes), else built from
            `config.encoder` (perception "learned" only).
    """
    learned = config.perception == "learned"
    if learned and encoders is None:
        encoders = episode_encoders(config, scene.labels, device)
    start = scene.start_state.numpy().astype(np.float64)
    return OnlineMapper(config.map, config.streaming, center=start[:2], device=device,
                        seed=seed, semantic=config.semantic if learned else None,
                        encoders=encoders if learned else None, query=query, field_bounds=scene.bounds,
                        perception=config.perception,
                        target_label=None if learned else scene.labels.by_name(target).id)
