"""FisherRF and Bayes' Rays against independent autograd computations on a tiny splat."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.helpers import all_devices
from vista.cameras import Cameras
from vista.geometry import look_at
from vista.score.base import ScoringState
from vista.score.bayesrays import BayesRaysScorer, DeformationGrid
from vista.score.fisherrf import FisherRFScorer, model_inputs
from vista.splat.model import GaussianModel
from vista.splat.reference import rasterize_reference

W = H = 12
K = torch.tensor([[14.0, 0, 6.0], [0, 14.0, 6.0], [0, 0, 1]])


def _model(device, count=5, seed=0, sh_degree=1):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-0.4, 0.4, size=(count, 3)).astype(np.float32)
    colors = rng.uniform(0.2, 0.8, size=(count, 3)).astype(np.float32)
    model = GaussianModel.from_points(points, colors, scales=np.full(count, 0.18, np.float32), sh_degree=sh_degree, opacity=0.6, device=device)
    with torch.no_grad():  # non-trivial higher SH bands and anisotropy so every group matters
        model.shN.copy_(torch.as_tensor(rng.normal(0, 0.2, size=model.shN.shape), dtype=torch.float32))
        model.log_scales.add_(torch.as_tensor(rng.normal(0, 0.2, size=(count, 3)), dtype=torch.float32, device=device))
    return model


def _cams(eyes) -> Cameras:
    c2w = torch.stack([look_at(torch.tensor(e, dtype=torch.float32), torch.zeros(3)) for e in eyes])
    return Cameras(K, c2w, W, H)


def _fisher_by_pixels(model, c2w) -> torch.Tensor:
    """Independent FisherRF diagonal: loop over pixels of the twin, training parameters as leaves."""
    leaves = {
        "means": model.means.detach().clone().requires_grad_(True),
        "sh0": model.sh0.detach().clone().requires_grad_(True),
        "shN": model.shN.detach().clone().requires_grad_(True),
        "log_scales": model.log_scales.detach().clone().requires_grad_(True),
        "opacity_logits": model.opacity_logits.detach().clone().requires_grad_(True),
    }
    quats = model.quats.detach() / model.quats.detach().norm(dim=-1, keepdim=True)
    image = rasterize_reference(
        leaves["means"], quats, torch.exp(leaves["log_scales"]), torch.sigmoid(leaves["opacity_logits"]),
        torch.cat([leaves["sh0"], leaves["shN"]], dim=1), Cameras(K, c2w, W, H), sh_degree=model.sh_degree,
    ).rgb.sum(dim=-1)
    totals = {k: torch.zeros_like(v) for k, v in leaves.items()}
    for i in range(H):
        for j in range(W):
            grads = torch.autograd.grad(image[i, j], list(leaves.values()), retain_graph=True, allow_unused=True)
            for key, g in zip(leaves, grads):
                if g is not None:
                    totals[key] += g * g
    order = ["means", "sh0", "shN", "log_scales", "opacity_logits"]
    return torch.cat([totals[k].reshape(-1) for k in order])


@all_devices
def test_fisherrf_scores_and_greedy_selection_match_autograd(device):
    model = _model(device)
    train = _cams([(0, -2.0, 0.8), (2.0, 0, 0.6)])
    cand = _cams([(0, 2.0, 0.7), (-2.0, 0.1, 0.9), (0.1, -2.0, 1.0), (1.4, 1.4, 0.2)])
    state = ScoringState(model, train)
    scorer = FisherRFScorer()
    h_train = sum(_fisher_by_pixels(model, c) for c in train.c2w).cpu()
    h_views = torch.stack([_fisher_by_pixels(model, c) for c in cand.c2w]).cpu()
    expected = (h_views / (h_train + 1e-6)).sum(dim=1)
    scores = scorer.score(state, cand).cpu()
    torch.testing.assert_close(scores, expected, rtol=2e-3, atol=1e-3)
    # Greedy: brute-force the same rule with H_train += H_view after each pick.
    picked, h = [], h_train.clone()
    for _ in range(3):
        gains = (h_views / (h + 1e-6)).sum(dim=1)
        gains[picked] = -float("inf")
        best = int(torch.argmax(gains))
        picked.append(best)
        h = h + h_views[best]
    assert scorer.select(state, cand, 3) == picked
    # Without the cache the greedy loop re-renders and must agree.
    assert FisherRFScorer(cache_bytes=0).select(state, cand, 3) == picked


def test_fisherrf_parameter_groups_and_errors():
    model = _model("cpu", count=3)
    cams = _cams([(0, -2.0, 0.8)])
    state = ScoringState(model, cams)
    full = FisherRFScorer(params=("means", "sh_dc", "sh_rest", "log_scales", "opacity_logits", "quats"))
    inputs_size = 3 * (3 + 3 + 3 * 3 + 3 + 1 + 4)
    assert full.train_fisher(state).numel() == inputs_size
    assert FisherRFScorer(params=("means",)).train_fisher(state).numel() == 9
    # No training view: H_train = 0 and the score is the view's information over the damping.
    empty = ScoringState(model, Cameras(K, torch.zeros(0, 4, 4), W, H))
    h_train = full.train_fisher(empty)
    assert h_train.numel() == inputs_size and not bool(h_train.any())
    h_view = full.view_fisher(model_inputs(model), cams[0])
    torch.testing.assert_close(full.score(empty, cams), (h_view / 1e-6).sum()[None], rtol=1e-5, atol=0)
    with pytest.raises(ValueError, match="params"):
        FisherRFScorer(params=("rotations",))
    with pytest.raises(ValueError, match="damping"):
        FisherRFScorer(damping=0.0)
    with pytest.raises(ValueError, match="k: asked for 2 views from a pool of 1"):
        FisherRFScorer().select(state, cams, 2)


def test_deformation_grid_trilinear_weights():
    points = torch.tensor([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [0.3, 0.6, 0.9]])
    grid = DeformationGrid.assign(points, torch.zeros(3), torch.ones(3), 3)
    torch.testing.assert_close(grid.weights.sum(dim=1), torch.ones(3))
    # A displacement field linear in position is reproduced exactly by trilinear interpolation.
    axis = torch.linspace(0, 1, 3)
    vx, vy, vz = torch.meshgrid(axis, axis, axis, indexing="ij")
    vertices = torch.stack([vx, vy, vz], dim=-1).reshape(-1, 3)
    field = vertices @ torch.tensor([[0.1, 0.0, 0.2], [0.0, -0.3, 0.0], [0.05, 0.0, 0.1]]).T
    moved = grid.displace(points, field)
    expected = points + points @ torch.tensor([[0.1, 0.0, 0.2], [0.0, -0.3, 0.0], [0.05, 0.0, 0.1]]).T
    torch.testing.assert_close(moved, expected)
    with pytest.raises(ValueError, match="resolution"):
        DeformationGrid.build(points, 1)


def _hessian_by_pixels(model, cams, grid) -> torch.Tensor:
    """Reference H[v]: loop over pixels and channels, autograd w.r.t. the vertex offsets."""
    from vista.splat.sh import sh_to_color

    total = torch.zeros(grid.vertex_count)
    means = model.means.detach()
    quats = model.quats.detach() / model.quats.detach().norm(dim=-1, keepdim=True)
    for c2w in cams.c2w:
        centre = c2w[:3, 3]
        dirs = torch.nn.functional.normalize(means - centre, dim=-1)
        colors = sh_to_color(model.sh_degree, model.sh.detach(), dirs)
        offsets = torch.zeros(grid.vertex_count, 3, requires_grad=True)
        image = rasterize_reference(
            grid.displace(means, offsets), quats, model.scales().detach(), model.opacities().detach(), colors,
            Cameras(K, c2w, W, H),
        ).rgb
        for i in range(H):
            for j in range(W):
                for ch in range(3):
                    (g,) = torch.autograd.grad(image[i, j, ch], offsets, retain_graph=True)
                    total += g.square().sum(dim=1)
    return total


@all_devices
def test_bayesrays_hessian_matches_autograd_where_gaussians_do_not_share_vertices(device):
    # Two Gaussians in opposite corner cells of a 4^3 grid (no shared vertex): the per-Gaussian
    # Fisher approximation is exact, so it must equal the per-pixel autograd Hessian.
    means = torch.tensor([[-0.5, -0.5, -0.5], [0.5, 0.5, 0.5]])
    model = GaussianModel.from_points(means, torch.tensor([[0.9, 0.2, 0.1], [0.1, 0.5, 0.9]]), scales=torch.tensor([0.2, 0.25]), sh_degree=1, opacity=0.7, device=device)
    cams = _cams([(0.3, -2.5, 0.4), (2.4, 0.5, -0.2)])
    scorer = BayesRaysScorer(lod=2)
    state = ScoringState(model, cams)
    grid = DeformationGrid.assign(model.means.detach(), torch.full((3,), -0.6, device=device), torch.full((3,), 0.6, device=device), 4)
    hessian, _, rays = scorer.hessian(state, grid)
    cpu_model = model.to("cpu")
    cpu_grid = DeformationGrid.assign(cpu_model.means.detach(), torch.full((3,), -0.6), torch.full((3,), 0.6), 4)
    expected = _hessian_by_pixels(cpu_model, cams, cpu_grid)
    assert rays == 2 * W * H
    assert float(expected.max()) > 0
    torch.testing.assert_close(hessian.cpu(), expected, rtol=2e-3, atol=1e-6 * float(expected.max()))
    # The exact mode gives the same numbers here.
    exact, _, _ = BayesRaysScorer(lod=2, exact=True).hessian(state, grid)
    torch.testing.assert_close(exact.cpu(), expected, rtol=2e-3, atol=1e-6 * float(expected.max()))


def test_bayesrays_exact_mode_matches_autograd_with_overlap():
    model = _model("cpu", count=4, seed=2, sh_degree=0)
    cams = _cams([(0.2, -2.2, 0.5)])
    grid = DeformationGrid.build(model.means.detach(), 2)
    exact, _, _ = BayesRaysScorer(lod=1, exact=True).hessian(ScoringState(model, cams), grid)
    expected = _hessian_by_pixels(model, cams, grid)
    torch.testing.assert_close(exact, expected, rtol=2e-3, atol=1e-6 * float(expected.max()))
    approx, _, _ = BayesRaysScorer(lod=1).hessian(ScoringState(model, cams), grid)
    assert float(approx.sum()) > 0 and not torch.allclose(approx, expected, rtol=1e-3)


@all_devices
def test_bayesrays_score_is_the_mean_of_the_rendered_uncertainty(device):
    model = _model(device, count=5, seed=1)
    train = _cams([(0, -2.0, 0.8)])
    cand = _cams([(0, -2.1, 0.7), (0, 2.0, 0.7)])
    scorer = BayesRaysScorer(lod=3)
    state = ScoringState(model, train)
    hessian, grid, rays = scorer.hessian(state)
    variance = 1.0 / (hessian / rays + 1e-4 / 8**3)
    log_sigma = torch.log10(torch.sqrt((grid.weights**2 * variance[grid.corners]).sum(dim=1)))
    torch.testing.assert_close(scorer.gaussian_uncertainty(state), log_sigma)
    scores = scorer.score(state, cand)
    quats = model.normalized_quats().detach()
    for b in range(2):
        out = rasterize_reference(model.means.detach(), quats, model.scales().detach(), model.opacities().detach(), model.sh.detach(),
                                  cand[b].to(device), sh_degree=model.sh_degree, features=log_sigma[:, None])
        ray = (out.features[..., 0] + (1 - out.alpha) * -3.0).clamp(-3, 6)
        torch.testing.assert_close(scores[b], ((ray + 3) / 9).mean(), rtol=1e-4, atol=1e-5)
    # The camera next to the training view is more certain than the one behind the scene.
    assert float(scores[0]) < float(scores[1])
    with pytest.raises(ValueError, match="lod"):
        BayesRaysScorer(lod=0)
