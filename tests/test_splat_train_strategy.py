"""Densify / prune Strategy: exact clone / split / prune counts, Adam moments, statistics."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import torch

from tests.helpers import all_devices
from vista.cameras import Cameras
from vista.config import to_config
from vista.geometry import look_at
from vista.splat.inputs import SplatInputs
from vista.splat.model import GaussianModel, make_optimizer
from vista.splat.reference import project_reference
from vista.splat.strategy import Strategy, StrategyConfig, pixel_gradients, projection_jacobian

@pytest.fixture(autouse=True)
def _one_torch_thread():
    # Tiny tensors on a shared 2-core machine: torch's thread pool only adds contention.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


LRS = {"means": 0.01, "quats": 0.01, "log_scales": 0.01, "opacity_logits": 0.01, "sh0": 0.01, "shN": 0.01}


def _constructed_model(device: str = "cpu"):
    """8 Gaussians: 0-1 small (clone), 2-4 large (split; 4 nearly transparent), 5 never seen,
    6 transparent and quiet (prune), 7 quiet."""
    scales = np.array([0.005, 0.005, 0.05, 0.08, 0.05, 0.005, 0.005, 0.05])
    opacity = np.array([0.5, 0.5, 0.5, 0.5, 0.003, 0.5, 0.001, 0.5])
    means = np.arange(24, dtype=np.float32).reshape(8, 3) * 0.1
    quats = np.tile([1.0, 0.0, 0.0, 0.0], (8, 1))
    quats[3] = [math.cos(0.4), 0.0, math.sin(0.4), 0.0]  # a rotated one: samples follow its axes
    log_scales = np.log(np.stack([scales, scales, scales * 0.5], 1))
    logits = np.log(opacity / (1 - opacity))
    rng = np.random.default_rng(0)
    model = GaussianModel(means, quats, log_scales, logits, rng.normal(size=(8, 1, 3)), rng.normal(size=(8, 3, 3)), device=device)
    grad = np.array([1e-3, 5e-4, 1e-3, 3e-4, 2e-3, 0.0, 1e-5, 1e-4])
    count = np.array([2, 1, 4, 1, 1, 0, 3, 2])
    as_tensor = lambda a: torch.as_tensor(a, dtype=torch.float32, device=device)  # noqa: E731
    return model, as_tensor(grad * count), as_tensor(count)


def _adam_with_moments(model):
    optimizer = make_optimizer(model, LRS)
    loss = sum(((p - 0.1) ** 2).sum() for p in model.params().values())
    loss.backward()
    optimizer.step()
    optimizer.zero_grad(set_to_none=True)
    return optimizer


@all_devices
def test_refine_clones_splits_and_prunes_exact_counts(device):
    model, grad_sum, count = _constructed_model(device)
    optimizer = _adam_with_moments(model)
    before = {name: p.detach().clone() for name, p in model.params().items()}
    moments = {name: optimizer.state[p]["exp_avg"].clone() for name, p in model.params().items()}
    strategy = Strategy(StrategyConfig(percent_dense=0.01), scene_extent=1.0, seed=0)
    state = strategy.initial_state(model)
    state.grad_sum, state.count = grad_sum, count
    stats = strategy.refine(model, optimizer, state, step=600)
    # 8 + 2 clones + 3 splits x 2 samples - 3 split originals - (1 transparent + 2 samples of #4).
    assert (stats.cloned, stats.split, stats.pruned) == (2, 3, 3)
    assert len(model) == 10
    kept = [0, 1, 5, 7]
    means = model.means.detach()
    assert torch.equal(means[:4], before["means"][kept])
    assert torch.equal(means[4:6], before["means"][[0, 1]])  # clones are exact copies
    parents = [2, 3, 2, 3]  # split samples in order: one sample of each parent, then the next
    for row, parent in zip(range(6, 10), parents):
        assert torch.allclose(model.log_scales[row], before["log_scales"][parent] - math.log(1.6), atol=1e-6)
        assert torch.equal(model.sh0[row], before["sh0"][parent])
        offset = means[row] - before["means"][parent]
        sigma = float(torch.exp(before["log_scales"][parent]).max())
        assert 0 < float(offset.norm()) < 6 * sigma
    assert not torch.equal(means[6], means[8])  # two different samples of parent 2
    # Adam moments: kept rows keep theirs, new rows start at zero, tensors are the model's.
    for group in optimizer.param_groups:
        param = group["params"][0]
        assert param is model.params()[group["name"]]
        exp_avg = optimizer.state[param]["exp_avg"]
        assert exp_avg.shape == param.shape
        assert torch.equal(exp_avg[:4], moments[group["name"]][kept])
        assert not bool(exp_avg[4:].any())
    assert state.grad_sum.shape == (10,) and not bool(state.count.any())


def test_split_samples_follow_the_gaussian():
    """Statistics of many split samples: mean at the parent, covariance R S^2 R^T."""
    angle = 0.7
    quat = [math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]
    count = 4000
    model = GaussianModel(
        np.zeros((count, 3)), np.tile(quat, (count, 1)), np.tile(np.log([0.2, 0.05, 0.1]), (count, 1)),
        np.zeros(count), np.zeros((count, 1, 3)), device="cpu",
    )
    strategy = Strategy(StrategyConfig(prune_opacity=1e-9), scene_extent=1.0, seed=3)
    state = strategy.initial_state(model)
    state.grad_sum[:] = 1.0
    state.count[:] = 1.0
    strategy.refine(model, None, state, step=600)
    assert len(model) == 2 * count
    samples = model.means.detach().double().numpy()
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    expected = rot @ np.diag([0.2, 0.05, 0.1]) ** 2 @ rot.T
    np.testing.assert_allclose(samples.mean(0), 0.0, atol=0.01)
    np.testing.assert_allclose(np.cov(samples.T), expected, atol=2e-3)


def test_prune_by_screen_and_world_size_after_reset():
    model = GaussianModel.from_points(np.zeros((4, 3)), np.full((4, 3), 0.5), scales=[0.01, 0.5, 0.01, 0.01], opacity=0.5, sh_degree=0, device="cpu")
    config = StrategyConfig(reset_every=100, prune_world_size=0.1, prune_screen_size=20.0)
    strategy = Strategy(config, scene_extent=1.0)
    state = strategy.initial_state(model)
    state.max_radii = torch.tensor([5.0, 5.0, 25.0, 19.0])
    early = strategy.refine(model, None, state, step=100)  # not after the first reset yet
    assert early.pruned == 0 and len(model) == 4
    state.max_radii = torch.tensor([5.0, 5.0, 25.0, 19.0])
    late = strategy.refine(model, None, state, step=200)
    assert late.pruned == 2 and len(model) == 2  # #1 too big in the world, #2 on screen
    np.testing.assert_allclose(model.scales().detach()[:, 0].numpy(), [0.01, 0.01], rtol=1e-5)


def test_schedule_refine_and_opacity_reset():
    model = GaussianModel.from_points(np.random.default_rng(0).normal(size=(5, 3)), np.full((5, 3), 0.5), opacity=0.6, sh_degree=0, device="cpu")
    optimizer = _adam_with_moments(model)
    config = StrategyConfig(refine_start=20, refine_every=10, reset_every=30, refine_stop=100)
    strategy = Strategy(config, scene_extent=1.0)
    state = strategy.initial_state(model)
    refined = [step for step in range(0, 120) if strategy.step_post_backward(model, optimizer, state, step).refined]
    assert refined == [20, 30, 40, 50, 60, 70, 80, 90]
    np.testing.assert_allclose(model.opacities().detach().numpy(), 0.01, rtol=1e-4)
    assert not bool(optimizer.state[model.opacity_logits]["exp_avg"].any())


def test_cap_keeps_the_largest_gradients():
    model, grad_sum, count = _constructed_model()
    strategy = Strategy(StrategyConfig(max_gaussians=10, prune_opacity=1e-9), scene_extent=1.0)
    state = strategy.initial_state(model)
    state.grad_sum, state.count = grad_sum, count
    stats = strategy.refine(model, None, state, step=600)
    # Budget 2: the largest mean gradients are #4 (2e-3, split), then #0 and #2 (1e-3, the tie
    # goes to the lower index): #4 is split and #0 cloned.
    assert (stats.cloned, stats.split) == (1, 1) and len(model) == 10
    assert torch.equal(model.means.detach()[7], model.means.detach()[0])  # 7 originals kept, then the clone


def test_fallback_pixel_gradient_recovers_the_2d_gradient():
    """For a loss that depends on the means only through their projections, the least-squares
    recovery from the 3D gradient equals the 2D gradient (autograd through the torch twin)."""
    rng = np.random.default_rng(1)
    count = 30
    means = torch.tensor(rng.uniform(-0.5, 0.5, (count, 3)), dtype=torch.float32, requires_grad=True)
    viewmat = torch.linalg.inv(look_at([0.3, -3.0, 0.8], [0.0, 0.0, 0.0]))
    K = torch.tensor([[40.0, 0.0, 20.0], [0.0, 38.0, 15.0], [0.0, 0.0, 1.0]])
    inputs = SplatInputs(means, torch.tensor([[1.0, 0, 0, 0]]).repeat(count, 1), torch.full((count, 3), 0.05),
                         torch.full((count,), 0.5), torch.zeros(count, 3), viewmat, K, 40, 30, None, None,
                         torch.zeros(3), 0.01, 1e10, "cpu")
    means2d = project_reference(inputs)[0]
    cotangent = torch.as_tensor(rng.normal(size=(count, 2)), dtype=torch.float32)
    (means2d * cotangent).sum().backward()
    recovered = pixel_gradients(means.grad, projection_jacobian(means.detach(), viewmat, K))
    np.testing.assert_allclose(recovered.numpy(), cotangent.numpy(), rtol=1e-3, atol=1e-4)


@dataclass
class _NoScreenSpace:
    """A rasterizer output without means2d / radii (forces the strategy's fallback)."""

    rgb: torch.Tensor
    depth: torch.Tensor
    alpha: torch.Tensor
    features: torch.Tensor | None


def _scene(seed: int = 2, count: int = 60, device: str = "cpu"):
    rng = np.random.default_rng(seed)
    model = GaussianModel.from_points(rng.uniform(-0.6, 0.6, (count, 3)), rng.uniform(0, 1, (count, 3)), scales=np.full(count, 0.03), opacity=0.7, sh_degree=0, device=device)
    K = torch.tensor([[40.0, 0.0, 24.0], [0.0, 40.0, 16.0], [0.0, 0.0, 1.0]])
    camera = Cameras(K, look_at([0.0, -3.0, 0.5], [0.0, 0.0, 0.0]), 48, 32)  # on the host, as the trainer keeps it
    target = torch.as_tensor(rng.uniform(0, 1, (32, 48, 3)), dtype=torch.float32, device=device)
    return model, camera, target


@all_devices
def test_statistics_from_means2d_and_fallback_agree(device):
    """Gradient statistics: with means2d (rasterizer) they are |grad| x (W/2, H/2) for the
    Gaussians with radius > 0; the fallback through the 3D gradient gives nearly the same
    values for small Gaussians (a different, independent path)."""
    model, camera, target = _scene(device=device)
    strategy = Strategy(StrategyConfig(), scene_extent=1.0)
    state = strategy.initial_state(model)
    out = model.render(camera)
    strategy.step_pre_backward(model, state, 0, out, camera)
    ((out.rgb - target) ** 2).mean().backward()
    grad2d = out.means2d.grad.clone()
    strategy.step_post_backward(model, None, state, 0)
    visible = out.radii > 0
    assert int(visible.sum()) > 40
    expected = torch.sqrt((grad2d[:, 0] * 24.0) ** 2 + (grad2d[:, 1] * 16.0) ** 2)
    np.testing.assert_allclose(state.grad_sum.cpu().numpy(), torch.where(visible, expected, torch.zeros_like(expected)).cpu().numpy(), rtol=1e-6)
    assert torch.equal(state.count, visible.float())
    assert torch.equal(state.max_radii, out.radii.float())

    model.means.grad = None
    fallback_state = strategy.initial_state(model)
    out2 = model.render(camera)
    stripped = _NoScreenSpace(out2.rgb, out2.depth, out2.alpha, None)
    strategy.step_pre_backward(model, fallback_state, 0, stripped, camera)
    ((out2.rgb - target) ** 2).mean().backward()
    strategy.step_post_backward(model, None, fallback_state, 0)
    # Same radii rule as the rasterizer (float rounding may move a ceil by one pixel).
    radius_gap = (fallback_state.max_radii - out.radii.float()).abs()
    assert float(radius_gap.max()) <= 1.0 and float((radius_gap == 0).float().mean()) >= 0.95
    big = state.grad_sum > 0.1 * float(state.grad_sum.max())
    ratio = fallback_state.grad_sum[big] / state.grad_sum[big]
    assert int(big.sum()) >= 10
    assert float((ratio - 1).abs().median()) < 0.05


def test_bad_config_and_state_are_named():
    with pytest.raises(ValueError, match="refine_every"):
        StrategyConfig(refine_every=0)
    with pytest.raises(ValueError, match="unknown keys"):
        to_config(StrategyConfig, {"grad_thresh": 1.0})
    with pytest.raises(ValueError, match="scene_extent"):
        Strategy(scene_extent=0.0)
    model, camera, _ = _scene()
    strategy = Strategy()
    state = strategy.initial_state(model)
    state.resize(3)
    with pytest.raises(ValueError, match="state"):
        strategy.step_pre_backward(model, state, 0, None, camera)
    with pytest.raises(ValueError, match="camera: expected one camera"):
        strategy.step_pre_backward(model, strategy.initial_state(model), 0, None, camera.with_poses(camera.c2w.repeat(2, 1, 1)))
