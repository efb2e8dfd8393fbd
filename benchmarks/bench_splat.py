"""Benchmark of the Warp Gaussian splatting rasterizer: forward, forward+backward, Fisher diagonal.

Scenes follow gsplat's own rasterizer benchmark: random small Gaussians in view at 640x480
(means uniform in the view frustum between 2 and 8 m, scales log-uniform in [3, 15] mm, i.e. a
few pixels on screen, random rotations, opacities in [0.05, 1)), RGB colours, or F-channel
features composited with them.

    python -m benchmarks.bench_splat --device cuda:0 --record          # GPU sizes (100k, 500k, 1M)
    python -m benchmarks.bench_splat --small --record                  # CPU sizes
    python -m benchmarks.bench_splat --compare                         # cpu vs cuda:0, same inputs
    python -m benchmarks.bench_splat --stages --device cuda:0 --record # where the time goes
    python -m benchmarks.bench_splat --vs-gsplat --record              # gsplat side by side (CUDA)

--stages answers "host-bound or kernel-bound?" for the parity work: per call, the wall time, the
host time until the call returns (it includes the two syncs' waits), the GPU busy time (sum of
the device activities torch.profiler records, Warp's kernels included; CUDA only), then the
host time per renderer stage (cProfile, cumulative) and the GPU time of the heaviest kernels.
"""

from __future__ import annotations

import cProfile
import dataclasses
import math
import pathlib
import pstats
import statistics
import time
import traceback
from collections import defaultdict

import torch
import warp as wp

from benchmarks.common import parser, report, table, time_median
from vista import device as vista_device
from vista.cameras import Cameras
from vista.splat import inputs, renderer, tiles
from vista.splat.renderer import RasterSettings, fisher_diagonal, rasterize

DEFAULT = RasterSettings()

# Renderer stages whose host time --stages reports (cumulative: callees and sync waits included).
STAGES = {
    "prepare_inputs (validation)": inputs.prepare_inputs,
    "project": renderer._ProjectGaussians.forward,
    "bin_tiles (scan, sync, sort)": tiles.bin_tiles,
    "rasterize": renderer._RasterizeTiles.forward,
    "rasterize backward": renderer._RasterizeTiles.backward,
    "project backward": renderer._ProjectGaussians.backward,
}


def random_scene(n: int, width: int, height: int, n_features: int | None, seed: int, device: str):
    """Random small Gaussians inside the view frustum of an identity camera (OpenCV)."""
    gen = torch.Generator().manual_seed(seed)
    focal = 0.8 * width
    z = 2.0 + 6.0 * torch.rand(n, generator=gen)
    u = (torch.rand(n, generator=gen) - 0.5) * width / focal
    v = (torch.rand(n, generator=gen) - 0.5) * height / focal
    means = torch.stack([u * z, v * z, z], dim=-1)
    quats = torch.randn(n, 4, generator=gen)
    scales = torch.exp(torch.empty(n, 3).uniform_(math.log(0.003), math.log(0.015), generator=gen))
    opacities = 0.05 + 0.95 * torch.rand(n, generator=gen)
    colors = torch.rand(n, 3, generator=gen)
    features = None if not n_features else torch.randn(n, n_features, generator=gen)
    K = torch.tensor([[focal, 0.0, width / 2], [0.0, focal, height / 2], [0.0, 0.0, 1.0]])
    tensors = [means, quats, scales, opacities, colors]
    return [t.to(device) for t in tensors], Cameras(K, torch.eye(4), width, height).to(device), features


def make_calls(n, width, height, n_features, device, seed=0):
    """forward(settings=None), forward_backward(settings=None), fisher(settings=None) closures."""
    (means, quats, scales, opacities, colors), cams, features = random_scene(
        n, width, height, n_features, seed, device
    )
    cams = cams.to("cpu")  # the camera from the host, as the trainer passes it: one sync per call
    if features is not None:
        features = features.to(device)
    params = [means, quats, scales, opacities, colors] + ([features] if features is not None else [])
    leaves = [p.clone().requires_grad_(True) for p in params]

    def forward(settings=None):
        with torch.no_grad():
            return rasterize(means, quats, scales, opacities, colors, cams, features=features, settings=settings)

    gen = torch.Generator().manual_seed(seed + 1)
    cot_rgb = torch.randn(height, width, 3, generator=gen).to(device)
    cot_feat = None if features is None else torch.randn(height, width, n_features, generator=gen).to(device)

    def forward_backward(settings=None):
        feats = leaves[5] if features is not None else None
        out = rasterize(*leaves[:5], cams, features=feats, settings=settings)
        loss = (out.rgb * cot_rgb).sum() + out.depth.sum()
        if feats is not None:
            loss = loss + (out.features * cot_feat).sum()
        return torch.autograd.grad(loss, leaves)

    def fisher(settings=None):
        return fisher_diagonal(means, quats, scales, opacities, colors, cams, settings=settings)

    return forward, forward_backward, fisher


def run_timings(args) -> None:
    device = vista_device.resolve(args.device)
    if args.small:
        width, height, sizes, feature_sizes = 160, 120, [2_000, 10_000], [None, 16, 64]
    else:
        width, height, sizes, feature_sizes = 640, 480, [100_000, 500_000, 1_000_000], [None, 16, 64, 512]
    rows = []
    for n in sizes:
        for n_features in feature_sizes:
            forward, forward_backward, fisher = make_calls(n, width, height, n_features, device)
            t_fwd = time_median(forward, device, args.repeats, args.warmup)
            t_fb = time_median(forward_backward, device, args.repeats, args.warmup)
            atomic = dataclasses.replace(DEFAULT, reduced_backward=False)  # one atomic per pixel, for comparison
            t_fb_atomic = time_median(lambda: forward_backward(atomic), device, args.repeats, args.warmup)
            tiled = DEFAULT.tiled_forward
            other = dataclasses.replace(DEFAULT, tiled_forward=not tiled)  # the other forward kernels
            t_fwd_other = time_median(lambda: forward(other), device, args.repeats, args.warmup)
            t_fb_other = time_median(lambda: forward_backward(other), device, args.repeats, args.warmup)
            if not tiled:  # the columns read (tiled, pixel) whatever the default
                t_fwd, t_fwd_other, t_fb, t_fb_other = t_fwd_other, t_fwd, t_fb_other, t_fb
            t_fisher = f"{1e3 * time_median(fisher, device, args.repeats, args.warmup):.4g}" if n_features is None else "-"
            tiled_bwd = dataclasses.replace(DEFAULT, tiled_backward=True)  # the block-per-tile backward kernels
            t_fb_tiled_bwd = time_median(lambda: forward_backward(tiled_bwd), device, args.repeats, args.warmup)
            t_fisher_tiled = (f"{1e3 * time_median(lambda: fisher(tiled_bwd), device, args.repeats, args.warmup):.4g}"
                              if n_features is None else "-")
            hits = int((forward().radii > 0).sum())
            rows.append([
                n, f"{width}x{height}", "rgb" if n_features is None else f"rgb+{n_features}", hits,
                1e3 * t_fwd, 1e3 * t_fwd_other, 1e3 * t_fb, 1e3 * t_fb_other, 1e3 * t_fb_atomic, 1e3 * t_fb_tiled_bwd,
                t_fisher, t_fisher_tiled,
            ])
    headers = ["gaussians", "image", "channels", "visible", "forward (tiled fwd) ms", "forward (pixel fwd) ms",
               "fwd+bwd (tiled fwd) ms", "fwd+bwd (pixel fwd) ms", "fwd+bwd (atomic bwd) ms",
               "fwd+bwd (tiled bwd) ms", "fisher ms", "fisher (tiled bwd) ms"]
    notes = (
        f"Random small Gaussians in view (see bench_splat.py); median of {args.repeats} after {args.warmup} warm-up; "
        "fwd+bwd includes the loss and autograd; 'atomic bwd' uses the one-atomic-per-pixel backward kernels "
        "instead of the 32-lane block sums; 'tiled fwd' uses the 256-thread tile blocks with shared-memory batches "
        "(RasterSettings(tiled_forward=True); on CPU only with wp.config.enable_cpu_blocks, else both columns time the "
        "pixel kernels), 'pixel fwd' uses the one-thread-per-pixel forward kernels "
        "(tiled_forward=False); 'tiled bwd' uses the 256-thread tile blocks for the backward and the "
        "Fisher pass (tiled_backward=True; on CPU only with wp.config.enable_cpu_blocks, else it times "
        "the 32-lane kernels again), every other column the "
        f"{'tiled' if DEFAULT.tiled_backward else '32-lane reduced'} backward; atomic bwd, tiled bwd and fisher use "
        f"the {'tiled' if DEFAULT.tiled_forward else 'pixel'} forward."
    )
    report("bench_splat: Warp rasterizer", device, table(headers, rows), args.record, notes=notes)


GRAD_NAMES = ["means", "quats", "scales", "opacities", "sh", "features"]


def run_compare(args) -> None:
    """Same random inputs on cpu and cuda:0: max abs difference of outputs and gradients."""
    has_cuda = "cuda:0" in vista_device.available()
    if not has_cuda and args.compare_file is None:
        raise SystemExit("--compare needs a CUDA device (or --compare-file to save the CPU side)")
    width, height, n, n_features = 160, 120, 5_000, 32
    results = {}
    saved = pathlib.Path(args.compare_file) if args.compare_file else None
    # A GPU machine whose Warp has no CPU compiler compares against CPU results saved elsewhere.
    if has_cuda and saved is not None and saved.exists():
        results["cpu"] = torch.load(saved)
    for device in [d for d in ("cpu", "cuda:0") if d not in results and (d == "cpu" or has_cuda)]:
        (means, quats, scales, opacities, colors), cams, features = random_scene(n, width, height, n_features, 3, device)
        sh = torch.randn(n, 16, 3, generator=torch.Generator().manual_seed(4)).to(device) * 0.3
        leaves = [t.clone().requires_grad_(True) for t in (means, quats, scales, opacities, sh, features.to(device))]
        out = rasterize(*leaves[:5], cams, features=leaves[5])
        gen = torch.Generator().manual_seed(5)
        loss = sum(
            (o * torch.randn(o.shape, generator=gen).to(device)).sum()
            for o in (out.rgb, out.depth, out.alpha, out.features)
        )
        grads = torch.autograd.grad(loss, leaves)
        fisher = fisher_diagonal(means, quats, scales, opacities, sh, cams)
        results[device] = {
            "rgb": out.rgb, "depth": out.depth, "alpha": out.alpha, "features": out.features,
            **{f"grad {k}": g for k, g in zip(GRAD_NAMES, grads)},
            **{f"fisher {k}": v for k, v in fisher.items()},
        }
        if device == "cuda:0":  # the tiled backward too, compared below with the CPU's (per-pixel) gradients
            tiled_backward = DEFAULT.tiled_backward
            settings = dataclasses.replace(DEFAULT, tiled_backward=not tiled_backward)
            out = rasterize(*leaves[:5], cams, features=leaves[5], settings=settings)
            gen = torch.Generator().manual_seed(5)
            loss = sum(
                (o * torch.randn(o.shape, generator=gen).to(device)).sum()
                for o in (out.rgb, out.depth, out.alpha, out.features)
            )
            other = "pixel" if tiled_backward else "tiled"
            grads = torch.autograd.grad(loss, leaves)
            fisher = fisher_diagonal(means, quats, scales, opacities, sh, cams, settings=settings)
            results[device].update({f"grad {k} ({other} bwd)": g for k, g in zip(GRAD_NAMES, grads)})
            results[device].update({f"fisher {k} ({other} bwd)": v for k, v in fisher.items()})
    if not has_cuda:
        torch.save({k: v.detach() for k, v in results["cpu"].items()}, saved)
        print(f"saved the CPU side to {saved}; rerun with --compare --compare-file {saved} on a CUDA machine")
        return
    rows = []
    for key, other in results["cuda:0"].items():
        value = results["cpu"][key.split(" (")[0]]  # a "(tiled bwd)" row against the CPU's gradient
        other = other.cpu()
        diff = float((value.detach() - other.detach()).abs().max())
        scale = float(value.detach().abs().max())
        rows.append([key, list(value.shape), diff, diff / max(scale, 1e-30)])
    notes = (f"{n} Gaussians, SH degree 3, {n_features} features, {width}x{height}. CPU: the per-pixel backward "
             "kernels; rows marked '(tiled bwd)' / '(pixel bwd)' ran the other backward on cuda:0 "
             f"(tiled_backward={not DEFAULT.tiled_backward}) and compare it with the same CPU tensor.")
    report("bench_splat --compare: cpu vs cuda:0", "cuda:0", table(["tensor", "shape", "max abs diff", "relative"],
           rows), args.record, notes=notes)


def _host_seconds(fn, device: str, repeats: int) -> float:
    """Median time until fn() returns, without waiting for the GPU afterwards."""
    times = []
    for _ in range(repeats):
        wp.synchronize_device(device)
        begin = time.perf_counter()
        fn()
        times.append(time.perf_counter() - begin)
    wp.synchronize_device(device)
    return statistics.median(times)


def _stage_host_ms(fn, repeats: int) -> dict[str, float]:
    """Host ms per call spent in each of STAGES (cProfile cumulative time)."""
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(repeats):
        fn()
    profiler.disable()
    stats = pstats.Stats(profiler).stats  # (file, line, name) -> (calls, prim calls, tottime, cumtime, callers)
    out = {}
    for stage, function in STAGES.items():
        code = function.__code__
        entry = stats.get((code.co_filename, code.co_firstlineno, code.co_name))
        out[stage] = 0.0 if entry is None else 1e3 * entry[3] / repeats
    return out


def _device_activity_ms(fn, repeats: int) -> dict[str, float]:
    """GPU ms per call of each device activity (kernel name, memcpy, memset), by torch.profiler."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU, ProfilerActivity.CUDA]) as prof:
        for _ in range(repeats):
            fn()
        torch.cuda.synchronize()
    totals = defaultdict(float)
    for event in prof.key_averages():
        if "cuda" in str(event.device_type).lower():
            totals[event.key] += event.self_device_time_total / 1e3 / repeats  # us -> ms
    return dict(totals)


def run_stages(args) -> None:
    """Wall vs host vs GPU busy time of forward and forward+backward, then per stage and kernel."""
    device = vista_device.resolve(args.device)
    is_cuda = device.startswith("cuda")
    width, height, sizes = (160, 120, [2_000, 10_000]) if args.small else (640, 480, [100_000, 1_000_000])
    summary, stages, kernels = [], [], []
    for n in sizes:
        forward, forward_backward, _ = make_calls(n, width, height, None, device)
        for label, fn in (("forward", forward), ("fwd+bwd", forward_backward)):
            wall = 1e3 * time_median(fn, device, args.repeats, args.warmup)
            host = 1e3 * _host_seconds(fn, device, args.repeats)
            activity = _device_activity_ms(fn, args.repeats) if is_cuda else {}
            busy = sum(activity.values()) if is_cuda else None
            summary.append([n, f"{width}x{height}", label, wall, host, "-" if busy is None else busy,
                            "-" if busy is None else f"{100 * max(0.0, 1 - busy / wall):.0f} %"])
            per_stage = _stage_host_ms(fn, args.repeats)
            stages.append([n, label] + [per_stage[name] for name in STAGES])
            for name, ms in sorted(activity.items(), key=lambda item: -item[1])[:10]:
                kernels.append([n, label, name[:70], ms])
    notes = (f"RGB, random small Gaussians in view (see bench_splat.py); medians of {args.repeats} after "
             f"{args.warmup} warm-up. host: until the call returns (includes the validation and intersection-count "
             "syncs' waits); GPU busy: sum of the device activities in torch.profiler (CUDA only); GPU idle: "
             "1 - busy / wall, the part of the call the GPU waits for the host.")
    text = table(["gaussians", "image", "call", "wall ms", "host ms", "GPU busy ms", "GPU idle"], summary)
    text += "\n\nHost ms per call in each renderer stage (cProfile, cumulative, profiler overhead included):\n\n"
    text += table(["gaussians", "call"] + list(STAGES), stages)
    if kernels:
        text += "\n\nGPU ms per call of the ten heaviest device activities:\n\n"
        text += table(["gaussians", "call", "activity", "GPU ms"], kernels)
    report("bench_splat --stages: where the time goes", device, text, args.record, notes=notes)


GSPLAT_VERSION = "1.5.3"


def _gsplat_calls(gsplat, n, width, height, n_features, device, packed, seed=0):
    """gsplat's `rasterization` on random_scene's inputs: forward and forward+backward closures.

    RGB: colours + accumulated depth ("RGB+D", gsplat's sum_i w_i z_i, as our depth). Features:
    the F channels + depth (F + 1 channels; ours composites RGB, depth, alpha and F channels).
    """
    (means, quats, scales, opacities, colors), cams, features = random_scene(
        n, width, height, n_features, seed, device
    )
    viewmat, K = cams.w2c[0], cams.K  # gsplat takes loose matrices on the device
    values = colors if features is None else features.to(device)
    leaves = [t.clone().requires_grad_(True) for t in (means, quats, scales, opacities, values)]
    cot = _cotangents(width, height, n_features, device, seed)

    def render(tensors):
        out, _alpha, _meta = gsplat.rasterization(
            *tensors, viewmat[None], K[None], width, height, render_mode="RGB+D", packed=packed
        )
        return out[0, ..., :-1], out[0, ..., -1]

    def forward():
        with torch.no_grad():
            return render([means, quats, scales, opacities, values])

    def forward_backward():
        image, depth = render(leaves)
        loss = (image * cot).sum() + depth.sum()
        return torch.autograd.grad(loss, leaves)

    return forward, forward_backward


def _gswarp_calls(gswarp, n, width, height, device, seed=0):
    """gswarp's Inria-API rasterizer on random_scene's RGB inputs, same loss as _gsplat_calls.

    gswarp renders three channels only (the Inria rasterizer's NUM_CHANNELS), so it has no
    64-channel row. The identity OpenCV camera becomes the Inria matrices: viewmatrix = W2C^T,
    projmatrix = (P W2C)^T with the OpenGL-style P of the field of view (principal point centred).
    """
    (means, quats, scales, opacities, colors), cams, _ = random_scene(n, width, height, None, seed, device)
    viewmat, K = cams.w2c[0], cams.K  # the Inria API's matrices are built from these below
    quats = torch.nn.functional.normalize(quats, dim=-1)  # the Inria kernels take unit quaternions as given
    znear, zfar = 0.01, 100.0
    tan_x, tan_y = width / (2 * float(K[0, 0])), height / (2 * float(K[1, 1]))
    projection = torch.zeros(4, 4, device=device)
    projection[0, 0], projection[1, 1] = 1 / tan_x, 1 / tan_y
    projection[2, 2], projection[2, 3], projection[3, 2] = zfar / (zfar - znear), -zfar * znear / (zfar - znear), 1.0
    settings = gswarp.GaussianRasterizationSettings(
        image_height=height, image_width=width, tanfovx=tan_x, tanfovy=tan_y,
        bg=torch.zeros(3, device=device), scale_modifier=1.0, viewmatrix=viewmat.T.contiguous(),
        projmatrix=(projection @ viewmat).T.contiguous(), sh_degree=0, campos=torch.zeros(3, device=device),
        prefiltered=False, auto_tune_verbose=False,
    )
    rasterizer = gswarp.GaussianRasterizer(settings)
    leaves = [t.clone().requires_grad_(True) for t in (means, quats, scales, opacities, colors)]
    cot = _cotangents(width, height, None, device, seed)

    def render(tensors):
        mean, quat, scale, opacity, color = tensors
        screen = torch.zeros_like(mean, requires_grad=mean.requires_grad)  # the Inria API's 2D-gradient holder
        image, _radii, meta = rasterizer(means3D=mean, means2D=screen, opacities=opacity[:, None],
                                         colors_precomp=color, scales=scale, rotations=quat)
        return image.permute(1, 2, 0), meta.depth[0]

    def forward():
        with torch.no_grad():
            return render([means, quats, scales, opacities, colors])

    def forward_backward():
        image, depth = render(leaves)
        loss = (image * cot).sum() + depth.sum()
        return torch.autograd.grad(loss, leaves)

    return forward, forward_backward


def _cotangents(width, height, n_features, device, seed):
    """The random image cotangent both systems' fwd+bwd use (RGB or the F feature channels)."""
    gen = torch.Generator().manual_seed(seed + 1)
    return torch.randn(height, width, 3 if n_features is None else n_features, generator=gen).to(device)


def _ours_vs_calls(n, width, height, n_features, device, seed=0, settings=None):
    """Our rasterize on the same inputs and loss as _gsplat_calls (features composited beside RGB)."""
    (means, quats, scales, opacities, colors), cams, features = random_scene(
        n, width, height, n_features, seed, device
    )
    features = None if features is None else features.to(device)
    cams = cams.to("cpu")  # host camera (the trainer's call); gsplat takes its matrices on the device
    params = [means, quats, scales, opacities, colors if features is None else features]
    leaves = [p.clone().requires_grad_(True) for p in params]
    rgb_leaf = None if features is None else colors.clone().requires_grad_(True)
    cot = _cotangents(width, height, n_features, device, seed)

    def render(tensors, rgb):
        if features is None:
            out = rasterize(*tensors, cams, settings=settings)
            return out.rgb, out.depth
        out = rasterize(*tensors[:4], rgb, cams, features=tensors[4], settings=settings)
        return out.features, out.depth

    def forward():
        with torch.no_grad():
            return render(params, colors)

    def forward_backward():
        image, depth = render(leaves, rgb_leaf)
        loss = (image * cot).sum() + depth.sum()
        return torch.autograd.grad(loss, leaves)

    return forward, forward_backward


def _psnr(a: torch.Tensor, b: torch.Tensor) -> float:
    """PSNR of b against a, peak = a's range (images in [0, 1]; features are not)."""
    peak = float(a.max() - a.min()) or 1.0
    mse = float(((a - b) ** 2).mean())
    return float("inf") if mse == 0 else 10 * math.log10(peak * peak / mse)


def _cosine(a: torch.Tensor, b: torch.Tensor) -> float:
    return float(torch.nn.functional.cosine_similarity(a.reshape(1, -1).double(), b.reshape(1, -1).double()))


def _peak_bytes(fn, device: str) -> int:
    """Peak GPU memory one call adds above what was allocated before it (torch's allocator).

    Both systems allocate their buffers through torch; Warp's scan and radix sort take their
    scratch from Warp's own pool, added from its high-water mark when the call raised it.
    """
    torch.cuda.synchronize()
    before = torch.cuda.memory_allocated()
    torch.cuda.reset_peak_memory_stats()
    pool_before = wp.get_mempool_used_mem_high(device)
    result = fn()
    torch.cuda.synchronize()
    del result
    pool_extra = max(0, wp.get_mempool_used_mem_high(device) - pool_before)
    return torch.cuda.max_memory_allocated() - before + pool_extra


def run_vs_gsplat(args) -> None:
    """gsplat, gswarp and this rasterizer in one process, on the same inputs, on one CUDA device."""
    if "cuda:0" not in vista_device.available() or not (args.device or "cuda").startswith("cuda"):
        raise SystemExit("--vs-gsplat needs a CUDA device (gsplat has no CPU path)")
    device = vista_device.resolve(args.device or "cuda:0")
    try:
        import gsplat
    except ImportError as error:
        raise SystemExit(f"--vs-gsplat needs gsplat=={GSPLAT_VERSION} installed (optional benchmark dependency): {error}")
    if gsplat.__version__ != GSPLAT_VERSION:
        print(f"note: gsplat {gsplat.__version__} installed; the figures to reach were measured with {GSPLAT_VERSION}")
    try:
        import gswarp
    except ImportError as error:
        gswarp = None
        print(f"note: gswarp not installed ({error}); its columns read 'not installed'")
    width, height = 640, 480
    sizes = [100_000] if args.small else [100_000, 500_000, 1_000_000]
    rows, agreement = [], []
    for n in sizes:
        for n_features in (None, 64):
            ours_fwd, ours_fb = _ours_vs_calls(n, width, height, n_features, device)
            times = {"ours": (time_median(ours_fwd, device, args.repeats, args.warmup),
                              time_median(ours_fb, device, args.repeats, args.warmup))}
            other = dataclasses.replace(DEFAULT, tiled_backward=not DEFAULT.tiled_backward)  # the other backward
            _, other_fb = _ours_vs_calls(n, width, height, n_features, device, settings=other)
            other_backward_fb = time_median(other_fb, device, args.repeats, args.warmup)
            del other_fb
            theirs = {}
            for packed in (True, False):
                g_fwd, g_fb = _gsplat_calls(gsplat, n, width, height, n_features, device, packed)
                theirs[packed] = (g_fwd, g_fb)
                times[packed] = (time_median(g_fwd, device, args.repeats, args.warmup),
                                 time_median(g_fb, device, args.repeats, args.warmup))
            gswarp_cells, gswarp_psnr = ["not installed"] * 3, "not installed"
            if gswarp is not None and n_features is not None:
                gswarp_cells, gswarp_psnr = ["RGB only"] * 3, "RGB only"
            elif gswarp is not None:
                try:
                    w_fwd, w_fb = _gswarp_calls(gswarp, n, width, height, device)
                    w_times = (time_median(w_fwd, device, args.repeats, args.warmup),
                               time_median(w_fb, device, args.repeats, args.warmup))
                    gswarp_cells = [1e3 * w_times[0], 1e3 * w_times[1], _peak_bytes(w_fb, device) / 2**20]
                    gswarp_psnr = _psnr(w_fwd()[0], ours_fwd()[0])
                    del w_fwd, w_fb
                except Exception as error:  # a third-party failure must not cost the gsplat rows
                    traceback.print_exc()
                    gswarp_cells, gswarp_psnr = [f"failed: {type(error).__name__}"] * 3, "failed"
            # The faster of gsplat's two layouts per call is the figure to reach.
            best_fwd = min(times[True][0], times[False][0])
            best_fb = min(times[True][1], times[False][1])
            mem_ours = _peak_bytes(ours_fb, device)
            packed_fb = True if times[True][1] <= times[False][1] else False
            mem_theirs = _peak_bytes(theirs[packed_fb][1], device)
            channels = "rgb" if n_features is None else f"{n_features}"
            rows.append([
                n, channels, 1e3 * times["ours"][0], 1e3 * best_fwd, times["ours"][0] / best_fwd,
                1e3 * times["ours"][1], 1e3 * best_fb, times["ours"][1] / best_fb, 1e3 * other_backward_fb,
                mem_ours / 2**20, mem_theirs / 2**20, mem_ours / max(mem_theirs, 1), *gswarp_cells,
                f"{1e3 * times[True][0]:.3g} / {1e3 * times[False][0]:.3g}",
                f"{1e3 * times[True][1]:.3g} / {1e3 * times[False][1]:.3g}",
            ])
            image_ours, depth_ours = ours_fwd()
            image_theirs, depth_theirs = theirs[True][0]()
            grads_ours, grads_theirs = ours_fb(), theirs[True][1]()
            agreement.append([n, channels, _psnr(image_theirs, image_ours), _psnr(depth_theirs, depth_ours)]
                             + [_cosine(a, b) for a, b in zip(grads_ours, grads_theirs)] + [gswarp_psnr])
            del ours_fwd, ours_fb, theirs
            torch.cuda.empty_cache()
    headers = ["gaussians", "channels", "fwd ms", "gsplat fwd ms", "fwd ratio", "fwd+bwd ms", "gsplat fwd+bwd ms",
               "fwd+bwd ratio", f"fwd+bwd ms ({'pixel' if DEFAULT.tiled_backward else 'tiled'} bwd)",
               "peak MiB", "gsplat peak MiB", "memory ratio", "gswarp fwd ms", "gswarp fwd+bwd ms", "gswarp peak MiB",
               "gsplat fwd packed / unpacked", "gsplat fwd+bwd packed / unpacked"]
    text = table(headers, rows)
    text += ("\n\nAgreement of the renders (PSNR of ours against gsplat's, dB; gswarp's against ours) and "
             "gradients (cosine, ours against gsplat's):\n\n")
    text += table(["gaussians", "channels", "image PSNR", "depth PSNR", "cos means", "cos quats", "cos scales",
                   "cos opacities", "cos colours / features", "gswarp image PSNR"], agreement)
    gswarp_version = gswarp.__version__ if gswarp is not None else "not installed"
    versions = f"gsplat {gsplat.__version__}, gswarp {gswarp_version}, warp {wp.config.version}, torch {torch.__version__}"
    notes = (f"{versions}. {width}x{height}, random small Gaussians in view (random_scene); CUDA events, median of "
             f"{args.repeats} after {args.warmup} warm-up, all in this process on this card, inputs identical. "
             "ratio = ours / gsplat's faster layout (packed or not; both listed). fwd+bwd: loss = <image, random "
             "cotangent> + sum(depth), gradients of every Gaussian tensor. RGB: all render colour + accumulated "
             "depth; 64: gsplat renders 64 channels + depth, ours RGB + depth + alpha + 64 feature channels; "
             "gswarp (Inria API) renders 3 channels only. fwd+bwd ms: RasterSettings().tiled_backward = "
             f"{DEFAULT.tiled_backward}; the column after the ratio times the other backward kernels. peak: GPU memory a fwd+bwd call adds above its inputs.")
    report("bench_splat --vs-gsplat: side by side with gsplat and gswarp", device, text, args.record, notes=notes)


def main() -> None:
    options = parser("Warp Gaussian splatting rasterizer: forward, backward, Fisher")
    options.add_argument("--compare", action="store_true", help="cpu vs cuda:0 differences on the same inputs")
    options.add_argument("--compare-file", default=None, help="with --compare: save (no CUDA) or load (CUDA) the CPU side")
    options.add_argument("--stages", action="store_true", help="wall / host / GPU busy time, per stage and kernel")
    options.add_argument("--vs-gsplat", action="store_true", help=f"gsplat {GSPLAT_VERSION} and gswarp side by side (CUDA)")
    args = options.parse_args()
    if args.compare:
        run_compare(args)
    elif args.stages:
        run_stages(args)
    elif args.vs_gsplat:
        run_vs_gsplat(args)
    else:
        run_timings(args)


if __name__ == "__main__":
    main()
