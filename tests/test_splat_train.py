"""Trainer: held-out PSNR on a simulated RGB-D capture, per-parameter-group descent (a sign
error in any gradient fails), loss terms, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from tests.helpers import all_devices
from vista.cameras import Cameras
from vista.config import to_config
from vista.data.frame import PosedFrame
from vista.geometry import look_at
from vista.metrics.image import psnr, ssim
from vista.splat.model import GaussianModel
from vista.splat.strategy import StrategyConfig
from vista.splat.trainer import TrainConfig, Trainer, look_at_box, scene_extent_of


@pytest.fixture(autouse=True)
def _one_torch_thread():
    # Tiny tensors on a shared 2-core machine: torch's thread pool only adds contention.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _ground_truth(count: int = 120, seed: int = 0) -> GaussianModel:
    """Anisotropic, rotated, view-dependent (SH degree 1) Gaussians in a unit box."""
    rng = np.random.default_rng(seed)
    quats = rng.normal(size=(count, 4))
    return GaussianModel(
        rng.uniform(-0.7, 0.7, (count, 3)),
        quats / np.linalg.norm(quats, axis=1, keepdims=True),
        np.log(rng.uniform(0.04, 0.16, (count, 3))),
        np.full(count, 1.5),
        rng.normal(0.0, 0.8, (count, 1, 3)),
        rng.normal(0.0, 0.5, (count, 3, 3)),
        device="cpu",
    )


def _frames_of(model: GaussianModel, count: int = 8, width: int = 32, height: int = 24) -> list[PosedFrame]:
    K = torch.tensor([[28.0, 0.0, width / 2], [0.0, 28.0, height / 2], [0.0, 0.0, 1.0]])
    frames = []
    for i in range(count):
        angle = 2 * math.pi * i / count
        c2w = look_at([2.6 * math.cos(angle), 2.6 * math.sin(angle), 0.6 * math.cos(3 * angle)], [0.0, 0.0, 0.0])
        with torch.no_grad():
            out = model.render(Cameras(K, c2w, width, height))
        depth = torch.where(out.alpha > 0.5, out.depth / out.alpha.clamp(min=1e-6), torch.zeros_like(out.depth))
        frames.append(PosedFrame(rgb=out.rgb.clamp(0, 1), K=K, c2w=c2w, depth=depth, name=f"view{i}"))
    return frames


def _total_loss(trainer: Trainer) -> float:
    with torch.no_grad():
        return float(sum(trainer.loss(view)[0] for view in trainer.views))


NO_REFINE = StrategyConfig(refine_start=10**9, reset_every=0)
# Per-group learning rates large enough to move visibly within the test's few steps.
GROUP_CASES = {
    "means": (lambda p: p + torch.as_tensor(np.random.default_rng(1).normal(0, 0.04, p.shape), dtype=torch.float32), {"lr_means": 2e-3, "lr_means_final": 2e-3}),
    "log_scales": (lambda p: p + 0.5, {"lr_scales": 2e-2}),
    "quats": (lambda p: p + torch.as_tensor(np.random.default_rng(2).normal(0, 0.4, p.shape), dtype=torch.float32), {"lr_quats": 2e-2}),
    "opacity_logits": (lambda p: p - 2.0, {"lr_opacity": 0.1}),
    "sh0": (lambda p: p + torch.as_tensor(np.random.default_rng(3).normal(0, 0.5, p.shape), dtype=torch.float32), {"lr_sh0": 2e-2}),
    "shN": (lambda p: torch.zeros_like(p), {"lr_shN": 2e-2}),
}


@all_devices
@pytest.mark.parametrize("group", sorted(GROUP_CASES))
def test_each_parameter_group_descends(group, device):
    """Optimising one perturbed parameter group alone must reduce the loss (L1 + D-SSIM +
    depth): a sign error in that group's gradient makes the loss grow instead."""
    truth = _ground_truth()
    frames = _frames_of(truth)
    perturb, lrs = GROUP_CASES[group]
    state = truth.state_dict()
    state[group] = perturb(state[group])
    model = GaussianModel.empty(sh_degree=1, device=device)
    model.load_state_dict(state)
    config = TrainConfig(sh_degree=1, sh_degree_interval=0, depth_weight=0.1, optimize=(group,), strategy=NO_REFINE, **lrs)
    trainer = Trainer(model, frames, config, device=device, seed=0)
    frozen = {name: p.detach().clone() for name, p in model.params().items() if name != group}
    before = _total_loss(trainer)
    trainer.train(48)
    after = _total_loss(trainer)
    assert after < 0.75 * before, f"{group}: loss {before:.4f} -> {after:.4f}"
    for name, value in frozen.items():
        assert torch.equal(model.params()[name].detach(), value), f"{name} changed while only {group} trains"


def test_trains_on_simulated_rgbd_capture():
    """Depth-initialised training on a simulated RGB-D capture at 64x48: held-out PSNR rises
    well above the initialisation's (measured on CPU: about 16.9 dB before, 21-22 dB after)."""
    from vista.sim import capture_frames, make_scene

    frames = capture_frames(make_scene("easy", seed=0), num_frames=24, width=64, height=48, seed=0, device="cpu")
    train = [frame for i, frame in enumerate(frames) if i % 4 != 2]
    test = [frame for i, frame in enumerate(frames) if i % 4 == 2]
    config = TrainConfig(
        sh_degree=1, sh_degree_interval=100, init="depth", init_stride=4,
        strategy=StrategyConfig(refine_start=200, refine_every=100, refine_stop=201, reset_every=0),
    )
    trainer = Trainer(None, train, config, device="cpu", seed=0)
    assert len(trainer.model) == 18 * 12 * 16  # every 4th pixel of 18 frames, all with depth
    psnr_init, ssim_init = trainer.evaluate(test)
    results = trainer.train(300)
    psnr_final, ssim_final = trainer.evaluate(test)
    print(f"held-out PSNR {psnr_init:.2f} -> {psnr_final:.2f} dB, SSIM {ssim_init:.3f} -> {ssim_final:.3f}")
    assert psnr_final > psnr_init + 3.0
    assert ssim_final > ssim_init + 0.1
    assert results[200]["cloned"] + results[200]["split"] > 0  # the refinement ran inside the loop
    assert len(trainer.model) == results[-1]["num_gaussians"]
    # evaluate() is the mean of the per-frame metrics of clamped renders.
    rgb = trainer.render_frame(test[0]).rgb.clamp(0, 1)
    first_psnr = float(psnr(rgb, test[0].rgb))
    psnrs = [float(psnr(trainer.render_frame(f).rgb.clamp(0, 1), f.rgb)) for f in test]
    assert first_psnr == psnrs[0] and trainer.evaluate(test)[0] == pytest.approx(np.mean(psnrs), rel=1e-6)
    assert trainer.evaluate(test[:1])[1] == pytest.approx(float(ssim(rgb, test[0].rgb)), rel=1e-6)


def test_loss_terms_match_their_definitions():
    truth = _ground_truth(60)
    frames = _frames_of(truth, count=2)
    model = truth.to("cpu")
    with torch.no_grad():
        model.sh0.add_(0.3)
    trainer = Trainer(model, frames, TrainConfig(sh_degree=1, depth_weight=0.5, strategy=NO_REFINE), device="cpu")
    view = trainer.views[0]
    loss, terms, out = trainer.loss(view)
    valid = view.depth > 0
    l1 = (out.rgb - view.rgb).abs().mean()
    d_ssim = 1 - ssim(out.rgb, view.rgb)
    depth_l1 = (out.depth[valid] - view.depth[valid]).abs().mean()
    assert float(loss.detach()) == pytest.approx(float((0.8 * l1 + 0.2 * d_ssim + 0.5 * depth_l1).detach()), rel=1e-5)
    assert float(terms["depth_l1"].detach()) == pytest.approx(float(depth_l1.detach()), rel=1e-6)


def test_learning_rates_follow_inria():
    frames = _frames_of(_ground_truth(40), count=4)
    trainer = Trainer(None, frames, TrainConfig(init="random", init_random_count=50, sh_degree=3, scene_box=((-1, -1, -1), (1, 1, 1)), lr_means_steps=100, strategy=NO_REFINE), device="cpu")
    extent = scene_extent_of(torch.stack([f.c2w for f in frames]))
    centres = torch.stack([f.c2w[:3, 3] for f in frames])
    assert extent == pytest.approx(1.1 * float((centres - centres.mean(0)).norm(dim=1).max()))
    lrs = {group["name"]: group["lr"] for group in trainer.optimizer.param_groups}
    assert lrs["sh0"] == 2.5e-3 and lrs["shN"] == pytest.approx(2.5e-3 / 20) and lrs["opacity_logits"] == 0.05
    assert lrs["log_scales"] == 5e-3 and lrs["quats"] == 1e-3
    trainer.train(1)
    means_lr = lambda: next(g["lr"] for g in trainer.optimizer.param_groups if g["name"] == "means")  # noqa: E731
    assert means_lr() == pytest.approx(1.6e-4 * extent)
    trainer.step_count = 50
    trainer.train(1)
    assert means_lr() == pytest.approx(math.sqrt(1.6e-4 * 1.6e-6) * extent, rel=1e-6)  # halfway in log space
    trainer.step_count = 500
    trainer.train(1)
    assert means_lr() == pytest.approx(1.6e-6 * extent)


def test_training_is_deterministic_per_seed():
    # CPU only: on CUDA the rasterizer's atomic accumulation order may differ in the last bits.
    frames = _frames_of(_ground_truth(80), count=4)
    config = TrainConfig(
        init="random", init_random_count=60, sh_degree=1, scene_box=((-1, -1, -1), (1, 1, 1)), random_background=True,
        strategy=StrategyConfig(refine_start=5, refine_every=5, grad_threshold=1e-6, reset_every=0),
    )

    def run(seed: int) -> tuple[GaussianModel, list[int]]:
        trainer = Trainer(None, frames, config, device="cpu", seed=seed)
        results = trainer.train(12)
        return trainer.model, [r["view"] for r in results]

    (a, order_a), (b, order_b), (c, order_c) = run(0), run(0), run(1)
    assert len(a) > 60  # densification ran (split sampling is seeded too)
    assert order_a == order_b and len(a) == len(b)
    for name, param in a.params().items():
        assert torch.equal(param, b.params()[name]), name
    assert order_a != order_c or not torch.equal(a.means, c.means)
    # Every frame is used once per epoch (Inria's permutation order).
    assert sorted(order_a[:4]) == [0, 1, 2, 3] and sorted(order_a[4:8]) == [0, 1, 2, 3]


def test_train_equals_steps_one_at_a_time():
    """train(n) batches the host copies of the loss terms; results equal n separate step() calls."""
    truth = _ground_truth(60)
    frames = _frames_of(truth, count=3)
    for frame in frames[1:]:  # a frame without depth: its results lack the depth term
        frame.depth = None
    config = TrainConfig(init="random", init_random_count=50, sh_degree=1, scene_box=((-1, -1, -1), (1, 1, 1)),
                         depth_weight=0.1, strategy=StrategyConfig(refine_start=3, refine_every=3, grad_threshold=1e-6))
    batched = Trainer(None, frames, config, device="cpu", seed=4).train(7)
    single_trainer = Trainer(None, frames, config, device="cpu", seed=4)
    single = [single_trainer.step() for _ in range(7)]
    assert batched == single
    assert {"depth_l1" in r for r in batched} == {True, False}
    assert all(isinstance(r["loss"], float) for r in batched)


def test_look_at_box_closed_form_and_forward_facing_fallback():
    target = torch.tensor([0.3, -0.2, 0.5])
    K = torch.tensor([[40.0, 0.0, 30.0], [0.0, 40.0, 20.0], [0.0, 0.0, 1.0]])  # 60 x 40
    rng = np.random.default_rng(3)
    frames = []
    for distance in (2.0, 3.0, 4.0):  # median 3 m
        direction = rng.normal(size=3)
        eye = target + distance * torch.as_tensor(direction / np.linalg.norm(direction), dtype=torch.float32)
        frames.append(PosedFrame(rgb=torch.zeros(40, 60, 3), K=K, c2w=look_at(eye, target)))
    lower, upper = look_at_box(frames)
    half = 3.0 * 20.0 / 40.0  # median distance x tan(half the smaller field of view) = 3 x 20 / 40
    np.testing.assert_allclose(np.add(lower, upper) / 2, target.numpy(), atol=1e-5)
    np.testing.assert_allclose(np.subtract(upper, lower) / 2, [half] * 3, rtol=1e-5)
    # Forward-facing: parallel axes have no common point; the cube of the cameras' own extent.
    parallel = [PosedFrame(rgb=torch.zeros(40, 60, 3), K=K, c2w=look_at([x, 0.0, 0.0], [x, 5.0, 0.0]))
                for x in (-1.0, 0.0, 1.0, 2.0)]
    lower, upper = look_at_box(parallel)
    extent = scene_extent_of(torch.stack([f.c2w for f in parallel]))
    np.testing.assert_allclose(lower, [0.5 - extent, -extent, -extent], atol=1e-6)
    np.testing.assert_allclose(upper, [0.5 + extent, extent, extent], atol=1e-6)


def test_random_background_and_sh_schedule():
    frames = _frames_of(_ground_truth(40), count=3)
    config = TrainConfig(
        init="random", init_random_count=30, sh_degree=3, random_background=True, background=(0.2, 0.4, 0.6),
        sh_degree_interval=2, strategy=NO_REFINE,
    )
    # Default box: the cube of half-size extent around the camera centroid.
    default_box = Trainer(None, frames, config, device="cpu", seed=0)
    centre = torch.stack([f.c2w[:3, 3] for f in frames]).mean(0)
    assert bool(((default_box.model.means.detach() - centre).abs() <= default_box.extent + 1e-5).all())
    config.scene_box = ((-0.3, -0.3, -0.3), (0.3, 0.3, 0.3))
    trainer = Trainer(None, frames, config, device="cpu", seed=0)
    backgrounds, degrees = [], []
    for _ in range(7):
        degrees.append(trainer.active_sh_degree())
        trainer.step()
        out = trainer.last_output
        empty = out.alpha < 1e-6
        assert int(empty.sum()) > 10  # a few pixels see no Gaussian at all: they show the background
        backgrounds.append(out.rgb.detach()[empty][0])
    assert degrees == [0, 0, 1, 1, 2, 2, 3]
    assert len({tuple(b.tolist()) for b in backgrounds}) == 7  # a new colour every step
    with torch.no_grad():
        eval_out = trainer.render_frame(frames[0])
    empty = eval_out.alpha < 1e-6
    np.testing.assert_allclose(eval_out.rgb[empty].numpy(), np.tile([0.2, 0.4, 0.6], (int(empty.sum()), 1)), atol=1e-6)


def test_hydra_config_builds_the_dataclasses():
    """configs/splat/default.yaml composes to the dataclasses' defaults (their one source), and the
    NBV study's `splat.train` changes only what nbv.yaml names."""
    import dataclasses

    from vista.splat.streaming import StreamingConfig
    from vista.study.configs import compose

    splat = compose("replay", ["bag=x.mcap"], hydra_config=False).splat
    assert to_config(TrainConfig, splat.train) == TrainConfig()
    assert to_config(StreamingConfig, splat.streaming) == StreamingConfig()
    nbv = to_config(TrainConfig, compose("nbv", hydra_config=False).splat.train)
    assert nbv == dataclasses.replace(TrainConfig(), sh_degree=1, sh_degree_interval=100, init_max_points=3000,
                                      init_random_count=3000,
                                      strategy=dataclasses.replace(TrainConfig().strategy, refine_start=10000))


def test_bad_inputs_are_named():
    frames = _frames_of(_ground_truth(20), count=2)
    with pytest.raises(ValueError, match="frames"):
        Trainer(None, [], TrainConfig(), device="cpu")
    with pytest.raises(ValueError, match="unknown keys"):
        to_config(TrainConfig, {"lr_mean": 1.0})
    with pytest.raises(ValueError, match="init"):
        TrainConfig(init="sfm")
    with pytest.raises(ValueError, match="optimize"):
        Trainer(None, frames, TrainConfig(optimize=("colour",), init_random_count=10, scene_box=((-1, -1, -1), (1, 1, 1)), init="random"), device="cpu")
    small = PosedFrame(rgb=torch.zeros(10, 10, 3), K=frames[0].K, c2w=frames[0].c2w)
    with pytest.raises(ValueError, match="inconsistent"):
        Trainer(None, [frames[0], small], TrainConfig(), device="cpu")
