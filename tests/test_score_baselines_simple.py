"""Random and uniform-coverage selection against brute-force references."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vista.cameras import Cameras
from vista.geometry import look_at
from vista.score.base import ScoringState
from vista.score.simple import RandomScorer, UniformScorer

K = torch.tensor([[20.0, 0, 8], [0, 20.0, 8], [0, 0, 1]])


def _batch(eyes, targets) -> Cameras:
    c2w = torch.stack([look_at(torch.tensor(e, dtype=torch.float32), torch.tensor(t, dtype=torch.float32)) for e, t in zip(eyes, targets)])
    return Cameras(K, c2w, 16, 16)


def _brute_distance(c2w_a: np.ndarray, c2w_b: np.ndarray, scale: float, angle_weight: float) -> float:
    pa, pb = c2w_a[:3, 3], c2w_b[:3, 3]
    fa, fb = c2w_a[:3, 2], c2w_b[:3, 2]
    cos = np.clip(np.dot(fa, fb) / np.linalg.norm(fa) / np.linalg.norm(fb), -1, 1)
    return float(np.linalg.norm(pa - pb) / scale + angle_weight * np.arccos(cos) / np.pi)


def _brute_greedy(train: np.ndarray, cand: np.ndarray, k: int, angle_weight: float) -> list[int]:
    centres = np.concatenate([train[:, :3, 3], cand[:, :3, 3]])
    scale = float(np.linalg.norm(centres.max(0) - centres.min(0)))
    refs = list(train)
    picked = []
    for _ in range(k):
        best, best_value = None, -1.0
        for i in range(len(cand)):
            if i in picked:
                continue
            value = min(_brute_distance(cand[i], r, scale, angle_weight) for r in refs)
            if value > best_value + 1e-12:
                best, best_value = i, value
        picked.append(best)
        refs.append(cand[best])
    return picked


def test_uniform_picks_the_farthest_candidate_in_a_constructed_case():
    # Training cameras look at the origin from +x; candidates: two near them, one opposite (-x).
    train = _batch([(3, 0, 1), (3, 0.5, 1)], [(0, 0, 0)] * 2)
    cand = _batch([(3, 0.2, 1), (-3, 0, 1), (2.8, -0.3, 1), (0, 3, 1)], [(0, 0, 0)] * 4)
    state = ScoringState(model=None, train=train)
    scorer = UniformScorer()
    assert scorer.select(state, cand, 1) == [1]
    # Second pick: (0, 3, 1) is far from both the training cameras and the first pick.
    assert scorer.select(state, cand, 2) == [1, 3]
    scores = scorer.score(state, cand)
    train_np, cand_np = train.c2w.double().numpy(), cand.c2w.double().numpy()
    centres = np.concatenate([train_np[:, :3, 3], cand_np[:, :3, 3]])
    scale = float(np.linalg.norm(centres.max(0) - centres.min(0)))
    expected = [min(_brute_distance(c, t, scale, 1.0) for t in train_np) for c in cand_np]
    np.testing.assert_allclose(scores.numpy(), expected, rtol=1e-5)


@pytest.mark.parametrize("angle_weight", [0.25, 1.0, 4.0])
def test_uniform_greedy_matches_brute_force(angle_weight):
    rng = np.random.default_rng(3)
    eyes = rng.uniform(-4, 4, size=(20, 3))
    targets = rng.uniform(-1, 1, size=(20, 3))
    train = _batch(eyes[:3], targets[:3])
    cand = _batch(eyes[3:], targets[3:])
    picked = UniformScorer(angle_weight).select(ScoringState(None, train), cand, 6)
    assert picked == _brute_greedy(train.c2w.double().numpy(), cand.c2w.double().numpy(), 6, angle_weight)
    assert len(set(picked)) == 6


def test_uniform_angle_term_separates_co_located_cameras():
    # Same centre, different headings: only the angle term can tell them apart.
    train = _batch([(0, 0, 1)], [(1, 0, 1)])
    cand = _batch([(0, 0, 1)] * 3, [(1, 0.1, 1), (0, 1, 1), (-1, 0, 1)])
    scores = UniformScorer().score(ScoringState(None, train), cand).numpy()
    # All centres coincide -> scale 1; distances are angle / pi.
    expected = np.array([np.arctan(0.1), np.pi / 2, np.pi]) / np.pi
    np.testing.assert_allclose(scores, expected, atol=1e-5)


def test_uniform_without_training_cameras_starts_far_from_the_centroid():
    empty = Cameras(K, torch.zeros(0, 4, 4), 16, 16)
    eyes = [(1, 0, 1), (0, 1, 1), (-1, 0, 1), (6, 6, 1)]
    cand = _batch(eyes, [(x + 1, y, z) for x, y, z in eyes])  # one heading: position decides
    picked = UniformScorer().select(ScoringState(None, empty), cand, 2)
    assert picked[0] == 3 and len(set(picked)) == 2


def test_random_is_seeded_and_a_permutation():
    cand = _batch([(i, 0, 1) for i in range(10)], [(0, 5, 1)] * 10)
    state = ScoringState(None, cand[[0]])
    a = [RandomScorer(7).select(state, cand, 4) for _ in range(2)]
    assert a[0] == a[1]
    scorer = RandomScorer(7)
    first, second = scorer.select(state, cand, 4), scorer.select(state, cand, 4)
    assert first == a[0] and second != first  # the generator advances between calls
    expected = np.argsort(-np.random.default_rng(7).random(10), kind="stable")[:4].tolist()
    assert first == expected
    assert sorted(RandomScorer(1).select(state, cand, 10)) == list(range(10))


def test_select_rejects_k_larger_than_pool():
    cand = _batch([(1, 0, 1), (0, 1, 1)], [(0, 0, 1)] * 2)
    for scorer in (RandomScorer(0), UniformScorer()):
        with pytest.raises(ValueError, match="k: asked for 3 views from a pool of 2"):
            scorer.select(ScoringState(None, cand), cand, 3)
    with pytest.raises(ValueError, match="angle_weight"):
        UniformScorer(angle_weight=-1.0)
