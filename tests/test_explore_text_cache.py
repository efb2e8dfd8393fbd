"""Cached text embeddings stand in for the text model: same vectors, clear errors, an episode without it."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from tests import explore_helpers as H
from vista.explore import Episode
from vista.explore.mapping import episode_encoders
from vista.study.explore import episode_config
from vista.explore.text_cache import DEFAULT_PATH, CachedTextEncoder, build_cache, default_texts
from vista.plan.baselines import RandomPlanner


@pytest.fixture(scope="module")
def minilm():
    from vista.semantic import text_encoder

    return text_encoder("minilm", device="cpu")


def test_cache_returns_the_model_embeddings(tmp_path, minilm):
    path = tmp_path / "texts.json"
    build_cache(path, ["find the ladder", "a wooden step ladder"], text_encoder=minilm)
    build_cache(path, ["something to climb up"], text_encoder=minilm)  # adds, keeps the earlier ones
    cached = CachedTextEncoder(path, device="cpu")
    texts = ["something to climb up", "find the ladder", "a wooden step ladder"]
    assert set(cached.texts) == set(texts) and cached.dim == minilm.dim and cached.model == "minilm"
    assert torch.equal(cached.encode(texts), minilm.encode(texts))
    with pytest.raises(ValueError, match="no embedding of \\['find the sofa'\\]"):
        cached.encode(["find the sofa"])


def test_committed_cache_covers_the_study(minilm):
    cached = CachedTextEncoder(DEFAULT_PATH, device="cpu")
    texts = default_texts()
    assert set(texts) <= set(cached.texts)
    torch.testing.assert_close(cached.encode(texts), minilm.encode(texts), atol=1e-6, rtol=0)


def test_bad_cache_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="build it with"):
        CachedTextEncoder(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text(json.dumps({"format": "something else"}))
    with pytest.raises(ValueError, match="not a text-embedding cache"):
        CachedTextEncoder(tmp_path / "bad.json")
    with pytest.raises(ValueError, match="text_cache"):
        episode_config({"text_cache": ""})


def test_episode_runs_from_the_cache_without_the_text_model(monkeypatch):
    import vista.semantic.encoders.minilm as encoders

    def unavailable(*args, **kwargs):
        raise ImportError("the text model is not installed here")

    monkeypatch.setattr(encoders, "_load_minilm", unavailable)
    config = dataclasses.replace(episode_config(H.tiny_config("sim.budget=2.0")),
                                 text_cache=str(DEFAULT_PATH))
    scene = H.scene()
    image, text = episode_encoders(config, scene.labels, "cpu")
    assert isinstance(text, CachedTextEncoder)
    result = Episode(scene, "find the ladder", RandomPlanner(), config, seed=0, device="cpu").run()
    assert result.frames > 0 and result.train_steps > 0
    with pytest.raises(ValueError, match="only the label-text encoder"):
        episode_encoders(dataclasses.replace(config, encoder={"name": "clip", "text": "clip"}), scene.labels, "cpu")
