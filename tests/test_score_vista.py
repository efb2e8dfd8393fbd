"""VISTA-Score: trajectory scores against the formula, and the VistaScorer."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from tests.helpers import all_devices
from vista.cameras import Cameras
from vista.geometry import c2w_to_pose6, look_at, pose6_to_c2w
from vista.map.voxel_map import VoxelMap
from vista.score.base import ScoringState
from vista.score.gain import image_gains, trajectory_scores
from vista.score.vista_gain import VistaScorer
from vista.semantic.relevance import voxel_relevance
from vista.splat.model import GaussianModel
from vista.splat.snapshot import MapSnapshot

K = np.array([[8.0, 0.0, 8.0], [0.0, 8.0, 6.0], [0.0, 0.0, 1.0]])  # 16 x 12


def _points(seed=0, n=3000):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    return (p / np.linalg.norm(p, axis=1, keepdims=True)).astype(np.float32)


def _ring(n, seed, radius=3.0, z=0.4):
    rng = np.random.default_rng(seed)
    az = rng.uniform(0, 2 * np.pi, n)
    eyes = np.stack([radius * np.cos(az), radius * np.sin(az), np.full(n, z)], 1)
    return look_at(eyes, rng.normal(scale=0.2, size=(n, 3)))


def _map(device):
    vmap = VoxelMap([-1.6] * 3, [1.6] * 3, 0.1, device=device)
    vmap.integrate_points(_points(), features=np.random.default_rng(1).normal(size=(3000, 4)))
    vmap.integrate_cameras(Cameras(K, _ring(6, 1), 16, 12))
    voxel_relevance(vmap, [1.0, 0.0, 0.5, 0.0], mode="cosine")
    return vmap


@all_devices
def test_trajectory_scores_equal_formula_from_camera_gains(device):
    vmap = _map(device)
    t, p, c, gamma = 5, 4, 2.5, 0.8
    poses = _ring(t * p, 2).view(t, p, 4, 4)
    scores, g_i, g_s = trajectory_scores(vmap, Cameras(K, poses.reshape(-1, 4, 4), 16, 12), p, c=c, gamma=gamma,
                                         return_gains=True)
    single_i, single_s = image_gains(vmap, Cameras(K, poses.reshape(-1, 4, 4), 16, 12))
    assert torch.equal(g_i.reshape(-1), single_i) and torch.equal(g_s.reshape(-1), single_s)
    gi, gs = single_i.double().cpu().numpy().reshape(t, p), single_s.double().cpu().numpy().reshape(t, p)
    weights = gamma ** (p - np.arange(1, p + 1))
    expected = (weights * (c * gi + gs)).sum(1)
    np.testing.assert_allclose(scores.cpu().numpy(), expected, rtol=1e-6, atol=1e-7)
    assert gi.std() > 0.01 and gs.max() > 0.0  # the scene gives non-trivial gains
    # The planner's 6-vector poses give the same scores.
    six = c2w_to_pose6(poses)
    six_cameras = Cameras(K, pose6_to_c2w(six).reshape(-1, 4, 4), 16, 12)
    torch.testing.assert_close(trajectory_scores(vmap, six_cameras, p, c=c, gamma=gamma), scores, atol=1e-5, rtol=0)


def test_trajectory_scores_bad_input():
    vmap = _map("cpu")
    three = Cameras(K, _ring(3, 0), 16, 12)
    with pytest.raises(ValueError, match=r"cameras: expected T \* 2 cameras"):
        trajectory_scores(vmap, three, 2)
    with pytest.raises(ValueError, match="cameras: expected T"):
        trajectory_scores(vmap, Cameras(K, torch.zeros(0, 4, 4), 16, 12), 2)
    with pytest.raises(ValueError, match="waypoints"):
        trajectory_scores(vmap, three, 0)
    with pytest.raises(ValueError, match="cameras: expected a vista.cameras.Cameras"):
        trajectory_scores(vmap, _ring(2, 0), 2)
    with pytest.raises(ValueError, match="voxel_map"):
        trajectory_scores("map", three, 3)
    with pytest.raises(ValueError, match="gamma"):
        trajectory_scores(vmap, Cameras(K, _ring(2, 0), 16, 12), 2, gamma=float("nan"))


def _state(cameras):
    model = SimpleNamespace(means=torch.as_tensor(_points()))
    return ScoringState(model=model, train=Cameras(torch.as_tensor(K, dtype=torch.float32), cameras, 16, 12))


@all_devices
def test_vista_scorer_matches_manual_map_and_updates_recursively(device):
    train = _ring(8, 3)
    cands = Cameras(torch.as_tensor(K, dtype=torch.float32), _ring(10, 4, radius=2.5), 16, 12)
    scorer = VistaScorer(0.1, None, 1, bounds=([-1.6] * 3, [1.6] * 3), tie_break="index", device=device)
    state = _state(train[:4])
    first = scorer.score(state, cands)
    manual = VoxelMap([-1.6] * 3, [1.6] * 3, 0.1, device=device)
    manual.integrate_points(_points())
    manual.integrate_cameras(Cameras(K, train[:4], 16, 12))
    assert torch.equal(first, image_gains(manual, Cameras(K, cands.c2w, 16, 12))[0])
    cached = state.extras["vista_map"].vmap
    # More training cameras: the cached map is updated, not rebuilt, and equals a fresh build.
    state.train = Cameras(state.train.K, train, 16, 12)
    second = scorer.score(state, cands)
    assert state.extras["vista_map"].vmap is cached
    fresh = VistaScorer(0.1, None, 1, bounds=([-1.6] * 3, [1.6] * 3), device=device).score(_state(train), cands)
    assert torch.equal(second, fresh)
    assert float(second.sum()) < float(first.sum())  # more views seen, less to gain
    picked = scorer.select(state, cands, 3)
    assert picked == torch.argsort(-second, stable=True)[:3].tolist()
    # New points: rebuilt.
    state.model.means = state.model.means * 1.05
    scorer.score(state, cands)
    assert state.extras["vista_map"].vmap is not cached
    # Low-opacity Gaussians are left out when asked.
    state.model.opacities = torch.linspace(0, 1, len(state.model.means))
    thin = VistaScorer(0.1, None, 1, bounds=([-1.6] * 3, [1.6] * 3), min_opacity=0.5, device=device)
    assert thin.voxel_map(state).point_counts.sum() == int((state.model.opacities >= 0.5).sum())
    # A scorer with other parameters never reuses another scorer's cached map.
    coarse = VistaScorer(0.2, None, 1, bounds=([-1.6] * 3, [1.6] * 3), min_opacity=0.5, device=device)
    assert coarse.voxel_map(state).dims == (16, 16, 16)


def test_vista_scorer_min_opacity_with_a_gaussian_model():
    """A real GaussianModel (opacities() is a method): low-opacity Gaussians leave the map, and
    the gains equal a map built from the kept points only."""
    points = _points(n=600)
    model = GaussianModel.from_points(points, np.full((600, 3), 0.5, dtype=np.float32), sh_degree=0, device="cpu")
    opacity = torch.linspace(0.02, 0.98, 600)
    with torch.no_grad():
        model.opacity_logits.copy_(torch.logit(opacity))
    train = _ring(6, 8)
    state = ScoringState(model=model, train=Cameras(torch.as_tensor(K, dtype=torch.float32), train, 16, 12))
    cands = Cameras(torch.as_tensor(K, dtype=torch.float32), _ring(5, 9, radius=2.5), 16, 12)
    box = ([-1.6] * 3, [1.6] * 3)
    gains = VistaScorer(0.1, None, 1, bounds=box, min_opacity=0.5, device="cpu").score(state, cands)
    kept = VoxelMap(*box, 0.1, device="cpu")
    kept.integrate_points(points[opacity.numpy() >= 0.5])
    kept.integrate_cameras(Cameras(K, train, 16, 12))
    assert torch.equal(gains, image_gains(kept, Cameras(K, cands.c2w, 16, 12))[0])
    every = VistaScorer(0.1, None, 1, bounds=box, min_opacity=0.0, device="cpu").score(ScoringState(model=model, train=state.train), cands)
    assert not torch.equal(gains, every)
    # Nothing opaque enough: a map of free and unobserved space only, in the box of every point.
    none = VistaScorer(None, None, 1, resolution=16, padding=0.0, min_opacity=0.99, device="cpu")
    got = none.score(ScoringState(model=model, train=state.train), cands)
    lo, hi = points.min(0), points.max(0)
    empty = VoxelMap(lo, hi, float((hi - lo).max()) / 16, device="cpu")
    empty.integrate_cameras(Cameras(K, train, 16, 12))
    assert torch.equal(got, image_gains(empty, Cameras(K, cands.c2w, 16, 12))[0])
    assert none.voxel_map(ScoringState(model=model, train=state.train)).point_counts.numel() == 0


@all_devices
def test_vista_scorer_from_snapshot_with_semantics(device):
    rng = np.random.default_rng(5)
    points = torch.as_tensor(_points())
    features = torch.as_tensor(rng.normal(size=(len(points), 4)), dtype=torch.float32)
    train = _ring(6, 6)
    snap = MapSnapshot(points, torch.rand(len(points), 3), torch.ones(len(points)), features, Cameras(K, train, 16, 12))
    state = ScoringState(model=None, train=snap.cameras, extras={"snapshot": snap})
    cands = snap.cameras.with_poses(torch.cat([train[:3], _ring(2, 7)]))
    query = [0.0, 1.0, 0.0, 0.0]
    scorer = VistaScorer(None, 4.0, 2, resolution=32, semantic=True, c=3.0, query=query, device=device)
    score = scorer.score(state, cands)
    vmap = state.extras["vista_map"].vmap
    assert max(vmap.dims) == 32  # `resolution` voxels along the longest side of the box
    g_i, g_s = image_gains(vmap, Cameras(K, cands.c2w, 16, 12), far=4.0, pixel_stride=2)
    torch.testing.assert_close(score, 3.0 * g_i + g_s)
    assert float(g_s.max()) > 0.0


def test_candidates_in_unobserved_space_tie_at_gain_one_and_ties_break_by_the_seed():
    """G_I saturates: a camera whose voxel no training ray crossed stops every ray there (gain 1).
    Equal scores then break by index, or by one seeded permutation (the brute-force order)."""
    from vista.score.base import top_k

    model = SimpleNamespace(means=torch.as_tensor(_points(n=800)))
    train = Cameras(torch.as_tensor(K, dtype=torch.float32), _ring(2, 3), 16, 12)
    # Cameras inside the box, in the corner behind the sphere from the training cameras: unobserved.
    eyes = np.array([[1.4, 1.4, 1.4], [1.45, 1.35, 1.4], [1.35, 1.45, 1.45], [1.4, 1.4, 1.3]])
    inside = look_at(eyes, np.zeros((4, 3)))
    outside = _ring(4, 11)
    cands = Cameras(train.K, torch.cat([torch.as_tensor(outside), torch.as_tensor(inside)]).float(), 16, 12)
    scorer = VistaScorer(0.1, None, 1, bounds=([-1.6] * 3, [1.6] * 3), tie_break="index", device="cpu")
    state = ScoringState(model=model, train=train)
    gains = scorer.score(state, cands).double()
    classes = scorer.voxel_map(state).classes
    cells = np.floor((eyes + 1.6) / 0.1).astype(int)
    assert (classes[tuple(cells.T)] == 0).all()  # the constructed cameras do sit in unobserved voxels
    assert torch.equal(gains[4:], torch.ones(4, dtype=torch.float64)) and (gains[:4] < 1).all()
    # Lowest index rule: pool order among the tied.
    assert scorer.select(state, cands, 3) == [4, 5, 6]
    assert scorer.last_scores.tolist() == gains.tolist()
    for seed in (0, 1, 2):
        scorer.tie_break = np.random.default_rng(seed)
        rank = np.random.default_rng(seed).permutation(8)
        expected = sorted(range(8), key=lambda i: (-float(gains[i]), rank[i]))[:5]
        assert scorer.select(state, cands, 5) == expected
    # -inf (already picked) never beats a finite score, whatever the permutation.
    scores = torch.tensor([1.0, -torch.inf, 1.0, 0.5, -torch.inf])
    assert top_k(scores, 3) == [0, 2, 3]
    assert sorted(top_k(scores, 2, np.random.default_rng(4))) == [0, 2] and top_k(scores, 3, np.random.default_rng(4))[2] == 3


def _hole_state(scorer_kwargs=None):
    """The hole map of tests/test_map_pending.py as a scoring state: no Gaussian is opaque enough,
    so the map holds the carved ring and the one unobserved centre voxel."""
    from tests.map_helpers import hole_map

    reference = hole_map("cpu")
    model = SimpleNamespace(means=torch.tensor([[0.2, 0.2, 0.2], [2.8, 2.8, 0.8]]), opacities=torch.zeros(2))
    ring = [(i, j) for i in range(3) for j in range(3) if (i, j) != (1, 1)]
    eyes = np.array([[i + 0.5, j + 0.5, 0.5] for i, j in ring])
    train = Cameras(torch.tensor([[100.0, 0, 0.5], [0, 100.0, 0.5], [0, 0, 1]]), look_at(eyes, eyes + 10.0 * (eyes - [1.5, 1.5, 0.5])).float(), 1, 1)
    scorer = VistaScorer(1.0, None, 1, bounds=([0.0] * 3, [3.0, 3.0, 1.0]), min_opacity=0.5, tie_break="index",
                         device="cpu", **(scorer_kwargs or {}))
    state = ScoringState(model=model, train=train)
    assert torch.equal(scorer.voxel_map(state).classes, reference.classes)
    return scorer, state


def test_batch_aware_picks_spread_where_the_paper_gain_ties():
    """Eight candidates around one unobserved voxel, all staring at it: the paper's gain is 1 for
    each (a tie: the index rule takes neighbours 45 deg apart); the batch-aware gain counts the
    first pick's directions, so the second pick is the view from the opposite side."""
    from tests.map_helpers import HOLE_K, hole_candidates

    cands = Cameras(torch.as_tensor(HOLE_K, dtype=torch.float32), hole_candidates().float(), 4, 4)
    paper, state = _hole_state()
    assert paper.select(state, cands, 2) == [0, 1]
    assert paper.last_scores.tolist() == [1.0] * 8
    batch, state = _hole_state({"batch_aware": True})
    assert batch.select(state, cands, 2) == [0, 4]
    assert batch.last_scores.tolist() == [1.0] * 8  # the first step is the paper's
    for seed in range(4):
        batch.tie_break = np.random.default_rng(seed)
        first, second = batch.select(state, cands, 2)
        assert first == int(np.argmin(np.random.default_rng(seed).permutation(8))) and second == (first + 4) % 8
    # The map was only read: a later paper-gain score is unchanged.
    assert paper.score(state, cands).tolist() == [1.0] * 8


def test_batch_aware_selection_matches_brute_force():
    from tests.map_helpers import K_SMALL, ring_candidates, voxel_scene
    from tests.map_reference import BruteForce

    vmap, points, *_, c2w = voxel_scene("cpu")
    model = SimpleNamespace(means=torch.as_tensor(points, dtype=torch.float32))
    K8 = torch.as_tensor(K_SMALL, dtype=torch.float32)
    state = ScoringState(model=model, train=Cameras(K8, torch.as_tensor(c2w).float(), 8, 6))
    scorer = VistaScorer(0.25, None, 1, bounds=([0.0] * 3, [2.0, 2.0, 1.0]), batch_aware=True, device="cpu")
    cands = Cameras(K8, torch.as_tensor(ring_candidates(7, 31)).float(), 8, 6)
    picks = scorer.select(state, cands, 3)
    vmap.integrate_cameras(Cameras(K_SMALL, c2w, 8, 6))
    brute = BruteForce(scorer.voxel_map(state))
    assert torch.equal(scorer.voxel_map(state).classes, vmap.classes)
    stops = [brute.stops(K_SMALL, cands.c2w[b : b + 1].numpy(), 8, 6) for b in range(7)]
    for step, pick in enumerate(picks):
        scores = np.array([brute.gains(s).mean() for s in stops])
        if step == 0:
            np.testing.assert_allclose(scorer.last_scores.numpy(), scores, atol=1e-5)
        scores[picks[:step]] = -np.inf
        assert scores[pick] >= scores.max() - 1e-5, (step, pick, scores)
        brute.add(stops[pick])
    # The brute force's own greedy picks are the same views (no near ties in this scene).
    brute = BruteForce(scorer.voxel_map(state))
    own = []
    for _ in range(3):
        scores = np.array([brute.gains(s).mean() for s in stops])
        scores[own] = -np.inf
        own.append(int(np.argmax(scores)))
        brute.add(stops[own[-1]])
    assert own == picks
    paper = VistaScorer(0.25, None, 1, bounds=([0.0] * 3, [2.0, 2.0, 1.0]), device="cpu")
    assert picks != paper.select(ScoringState(model=model, train=state.train), cands, 3)  # the rule matters here


def test_batch_aware_with_one_pick_is_the_paper_selection():
    cands = Cameras(torch.as_tensor(K, dtype=torch.float32), _ring(12, 13, radius=2.5), 16, 12)
    picks = {}
    for flag in (False, True):
        scorer = VistaScorer(0.1, None, 1, bounds=([-1.6] * 3, [1.6] * 3), batch_aware=flag, device="cpu")
        scorer.tie_break = np.random.default_rng(3)
        picks[flag] = [scorer.select(_state(_ring(3, 1)), cands, 1) for _ in range(3)]
    assert picks[True] == picks[False]
    with pytest.raises(ValueError, match="batch_aware"):
        VistaScorer(batch_aware="yes")


def test_study_runs_vista_batch_beside_vista_and_records_coverage(tmp_path):
    """'method=[vista,vista-batch,random]': the batch-aware option is a method of its own (the
    vista target with batch_aware, VISTA's other values), continuing from the shared initial phase;
    every round records the test pixels left unobserved in the coverage map and the picks' cover
    of them, and round 1's state is the shared one, so its unobserved count is every method's."""
    from vista.study.configs import compose
    from vista.study.nbv import run, validate_results

    def study(name, *overrides):
        cfg = compose("nbv", ["+preset=tiny", "device=cpu", "log.rerun=false", "log.splat=false", "protocol.rounds=2", *overrides])
        return cfg, run(cfg, tmp_path / name)

    cfg, data = study("both", "method=[vista,vista-batch,random]", "method.vista.tie_break=index")
    validate_results(data)
    trials = {t["method"]: t for t in data["trials"]}
    assert list(trials) == ["vista", "vista-batch", "random"]
    vista, batch = trials["vista"]["params"], trials["vista-batch"]["params"]
    assert batch == dict(vista, batch_aware=True) and vista["batch_aware"] is False  # tie_break=index followed
    assert trials["vista-batch"]["evaluations"][0] == trials["vista"]["evaluations"][0]  # the shared initial phase
    pixels = cfg.data.max_test * cfg.data.width * cfg.data.height
    for trial in trials.values():
        assert len(trial["rounds"]) == 2
        for rnd in trial["rounds"]:
            cov = rnd["coverage"]
            assert cov["test_pixels"] == pixels and 0 <= cov["covered_pixels"] <= cov["unobserved_pixels"] <= pixels
            assert cov["unobserved_share"] == cov["unobserved_pixels"] / pixels
    first = {name: t["rounds"][0]["coverage"]["unobserved_pixels"] for name, t in trials.items()}
    assert len(set(first.values())) == 1 and first["vista"] > 0, first
    # The coverage map is the protocol's (one yardstick), not a method's: VISTA's grid does not move it.
    _, finer = study("finer", "method=[random]", "method.vista.resolution=24")
    assert [r["coverage"] for r in finer["trials"][0]["rounds"]] == [r["coverage"] for r in trials["random"]["rounds"]]
    with pytest.raises(ValueError, match="greedy and batch_aware"):
        study("both_rules", "method=[vista]", "method.vista.batch_aware=true", "method.vista.greedy=true")
