"""Benchmark of one full 3DGS training iteration: render + loss + backward + strategy + Adam.

Scene (as in bench_splat, after gsplat's rasterizer benchmark): random small Gaussians in the
view frustum of one camera (depth 2-8 m, scales log-uniform 3-15 mm, random rotations and
opacities), SH degree 3 (16 coefficients, all rendered from the first step).
The training target is the scene itself rendered with perturbed colours and its expected
depth, so the loss has the real terms (0.8 L1 + 0.2 D-SSIM + 0.1 depth L1) and gradients.

Columns:
- iteration: `Trainer.step()` end to end: render, loss, backward, the Strategy's gradient
  statistics (step_pre_backward / step_post_backward), Adam on every parameter group, and the
  one host sync that returns the loss terms.
- render+loss+backward: the same without strategy and optimizer.
- rasterizer fwd+bwd: the model's render (activations, SH, rasterizer) and its backward for a
  random cotangent on colour and depth alone; "rest" = iteration - that, i.e. what the loss
  (D-SSIM), the strategy statistics, Adam and the sync cost on top of the rasterizer.
- refine: one Strategy.refine (clone / split / prune) with ~2% of the Gaussians above the
  gradient threshold, half small (cloned), half large (split), Adam moments edited.

    python -m benchmarks.bench_train --device cuda:0 --record     # GPU: 640x480, 100k / 500k / 1M
    python -m benchmarks.bench_train --small --record             # CPU sizes
"""

from __future__ import annotations

import math
import statistics
import time

import torch
import warp as wp

from benchmarks.common import parser, report, table, time_median
from vista import device as vista_device
from vista.cameras import Cameras
from vista.data.frame import PosedFrame
from vista.splat.model import GaussianModel
from vista.splat.strategy import StrategyConfig
from vista.splat.trainer import TrainConfig, Trainer


def random_model(n: int, width: int, height: int, seed: int, device: str) -> tuple[GaussianModel, torch.Tensor]:
    """Random small Gaussians inside the view frustum of an identity camera; returns (model, K)."""
    gen = torch.Generator().manual_seed(seed)
    focal = 0.8 * width
    z = 2.0 + 6.0 * torch.rand(n, generator=gen)
    u = (torch.rand(n, generator=gen) - 0.5) * width / focal
    v = (torch.rand(n, generator=gen) - 0.5) * height / focal
    means = torch.stack([u * z, v * z, z], dim=-1)
    quats = torch.randn(n, 4, generator=gen)
    log_scales = torch.empty(n, 3).uniform_(math.log(0.003), math.log(0.015), generator=gen)
    logits = torch.logit(0.05 + 0.9 * torch.rand(n, generator=gen))
    sh0 = torch.randn(n, 1, 3, generator=gen)
    shN = 0.1 * torch.randn(n, 15, 3, generator=gen)
    model = GaussianModel(means, quats, log_scales, logits, sh0, shN, device=device)
    K = torch.tensor([[focal, 0.0, width / 2], [0.0, focal, height / 2], [0.0, 0.0, 1.0]])
    return model, K


def make_trainer(n: int, width: int, height: int, device: str, seed: int = 0) -> Trainer:
    model, K = random_model(n, width, height, seed, device)
    with torch.no_grad():
        target_model = model.to(device)
        target_model.sh0.add_(0.2 * torch.randn(n, 1, 3, generator=torch.Generator().manual_seed(seed + 1)).to(device))
        out = target_model.render(Cameras(K, torch.eye(4), width, height))
        depth = torch.where(out.alpha > 0.5, out.depth / out.alpha.clamp(min=1e-6), torch.zeros_like(out.depth))
    frame = PosedFrame(rgb=out.rgb.clamp(0, 1).cpu(), K=K, c2w=torch.eye(4), depth=depth.cpu(), name="target")
    config = TrainConfig(
        sh_degree=3, sh_degree_interval=0, depth_weight=0.1, scene_extent=5.0,
        strategy=StrategyConfig(refine_start=10**9, refine_stop=None, reset_every=0),
    )
    return Trainer(model, [frame], config, device=device, seed=seed)


def _sync(device: str) -> None:
    wp.synchronize_device(device)
    if device.startswith("cuda"):
        torch.cuda.synchronize(device)


def time_refine(trainer: Trainer, device: str, repeats: int) -> tuple[float, int]:
    """Median seconds of Strategy.refine on a fresh copy of the model each time; Gaussians after."""
    trainer.step()  # Adam moments exist
    saved = trainer.model.state_dict()
    n = len(trainer.model)
    gen = torch.Generator().manual_seed(7)
    chosen = torch.rand(n, generator=gen) < 0.02
    large = torch.rand(n, generator=gen) < 0.5
    times, size = [], n
    for _ in range(repeats):
        trainer.model.load_state_dict(saved)
        with torch.no_grad():
            # Half of the chosen ones larger than the clone / split boundary (1% of the extent).
            trainer.model.log_scales[large.to(device)] += math.log(20.0)
        trainer._setup_optimizer()
        trainer.step()
        state = trainer.strategy_state
        state.grad_sum = torch.where(chosen.to(device), 1.0, 0.0).to(device)
        state.count = torch.ones(n, device=device)
        _sync(device)
        begin = time.perf_counter()
        trainer.strategy.refine(trainer.model, trainer.optimizer, state, step=1000)
        _sync(device)
        times.append(time.perf_counter() - begin)
        size = len(trainer.model)
    return statistics.median(times), size


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    device = vista_device.resolve(args.device)
    if args.small:
        width, height, sizes = 160, 120, [2_000, 10_000]
    else:
        width, height, sizes = 640, 480, [100_000, 500_000, 1_000_000]
    rows = []
    for n in sizes:
        trainer = make_trainer(n, width, height, device)
        view = trainer.views[0]
        visible = int((trainer.model.render(view.camera).radii > 0).sum())

        def forward_backward():
            loss, _, _ = trainer.loss(view, trainer._background())
            loss.backward()
            trainer.optimizer.zero_grad(set_to_none=True)

        cotangent = torch.randn(height, width, 3, generator=torch.Generator().manual_seed(3)).to(device)

        def rasterizer_only():
            out = trainer.model.render(view.camera)  # the host camera the trainer passes (built once, above)
            ((out.rgb * cotangent).sum() + out.depth.sum()).backward()
            trainer.optimizer.zero_grad(set_to_none=True)

        t_iter = time_median(trainer.step, device, args.repeats, args.warmup)
        t_fb = time_median(forward_backward, device, args.repeats, args.warmup)
        t_raster = time_median(rasterizer_only, device, args.repeats, args.warmup)
        t_refine, after = time_refine(trainer, device, max(3, args.repeats // 3))
        rows.append([n, f"{width}x{height}", visible, 1e3 * t_iter, 1e3 * t_fb, 1e3 * t_raster,
                     1e3 * (t_iter - t_raster), 1e3 * t_refine, after])
    headers = ["gaussians", "image", "visible", "iteration ms", "render+loss+backward ms", "rasterizer fwd+bwd ms",
               "rest ms", "refine ms", "after refine"]
    notes = (
        f"One training iteration (see bench_train.py): SH degree 3, L1 + D-SSIM + depth loss, Adam on all groups, "
        f"strategy statistics; median of {args.repeats} after {args.warmup} warm-up."
    )
    if device == "cpu":
        notes += f" torch threads: {torch.get_num_threads()}."
    report("bench_train: training iteration", device, table(headers, rows), args.record, notes=notes)


if __name__ == "__main__":
    main()
