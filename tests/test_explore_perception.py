"""The perception fix of the object search: the label-text encoder's training targets at a thin
target's own pixels must clear the confirmation relevance from a few metres away (with patches
that average their pixels, a ladder rail one pixel wide loses to the wall behind it)."""

from __future__ import annotations

import numpy as np
import torch

from tests import explore_helpers as H
from vista.cameras import Cameras
from vista.explore.text_cache import CachedTextEncoder
from vista.geometry import intrinsics_from_fov
from vista.semantic import LabelTextEncoder, encode_query
from vista.semantic.relevance import relevance
from vista.sim import robot_for
from vista.study.explore import compose


def _target_pixel_relevance(object_weight: float) -> torch.Tensor:
    """LERF relevance of the encoder's patch features at the ladder's own pixels, in views from
    3 and 4 m looking at it (the CPU default's 64 x 48 camera and 4-pixel patches)."""
    cfg = compose(["text_cache=vista/explore/minilm_texts.json"])
    scene = H.scene("easy", seed=100, distance="medium")
    text = CachedTextEncoder(cfg.text_cache, device="cpu")
    encoder = LabelTextEncoder(scene.labels, text_encoder=text, patch_size=int(cfg.encoder.patch_size),
                               object_weight=object_weight, device="cpu")
    query = encode_query(text, str(cfg.query.text), tuple(cfg.semantic.relevance.negatives))
    width, height = int(cfg.camera.width), int(cfg.camera.height)
    K = intrinsics_from_fov(float(cfg.camera.fov_deg), width, height)
    target = np.asarray(scene.target.position[:2])
    angles = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
    states = [[*(target + r * np.array([np.cos(a), np.sin(a)])), a + np.pi] for r in (3.0, 4.0) for a in angles]
    views = scene.renderer("cpu").render(Cameras(K, robot_for(scene).camera_c2w(torch.tensor(states, dtype=torch.float32)), width, height))
    features = encoder.encode(views.rgb, views.labels)  # [B, h, w, l]
    patch = int(cfg.encoder.patch_size)
    per_pixel = features.repeat_interleave(patch, 1).repeat_interleave(patch, 2)[:, :height, :width]
    on_target = views.labels == scene.target.label_id
    assert int(on_target.sum()) > 100  # the ladder is in these views
    return relevance(per_pixel[on_target], query.positive, query.negatives)


def test_thin_target_supervision_clears_the_confirmation_relevance():
    cfg = compose([])
    confirm = float(cfg.detect.confirm_relevance)
    fixed = _target_pixel_relevance(float(cfg.encoder.object_weight))
    averaged = _target_pixel_relevance(1.0)  # the encoder before the fix
    assert float(fixed.median()) > confirm and float((fixed > confirm).float().mean()) > 0.8
    assert float(averaged.median()) < float(fixed.median()) - 0.05
    assert float((averaged > confirm).float().mean()) < 0.7
