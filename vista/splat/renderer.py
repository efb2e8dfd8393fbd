"""Differentiable Gaussian splatting renderer on Warp kernels (torch API).

`rasterize` renders colour, accumulated depth, alpha and any number of feature channels of one
camera (a `vista.cameras.Cameras` of length 1: `cams[i]`); it is differentiable w.r.t. means, quats, scales, opacities, colours / SH coefficients,
features and background through three thin torch.autograd.Functions over the kernels:

    _ProjectGaussians  (means, quats, scales)          -> means2d, conics, depths   vista_kernels/splat_project.py
    _ShadeGaussians    (means, sh)                     -> colours                   vista_kernels/splat_sh.py
    _RasterizeTiles    (means2d, conics, colours, opacities, depths, features, background)
                                                       -> rgb, depth, alpha, features  vista_kernels/splat_raster.py
                                                                                       (or splat_raster_tiled.py),
                                                                                       vista_kernels/splat_backward.py
                                                                                       (or splat_backward_tiled.py)
with the (non-differentiable) tile binning in between (vista_kernels/splat_tiles.py). Each stage has
a dense torch twin in vista/splat/reference.py, and the rules (constants, culling, termination)
are documented there once.

`fisher_diagonal` is the FisherRF diagonal H_j = sum_p (d sum_c rgb[p, c] / d theta_j)^2 for
one camera, in one pass (vista_kernels/splat_fisher.py).

Both take `settings=RasterSettings(...)` to choose between kernel variants with the same
results up to float rounding (default `RasterSettings()`). The device is that of `means` (or
`device=`); the kernels run on torch's current stream. Pass the camera on the host (a CPU
Cameras, as the trainer does): a call then costs one host sync on a GPU (a camera on the GPU
costs a second). `RenderOutput.means2d` is the projection's differentiable output:
`retain_grad()` it before backward to read the screen-space gradient used by Inria
densification. Design notes: docs/decisions.md (vista/splat/renderer.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import warp as wp

from vista_kernels import (
    splat_backward, splat_backward_tiled, splat_fisher, splat_project, splat_raster, splat_raster_tiled, splat_sh,
)
from vista import device as vista_device
from vista.splat import inputs as splat_inputs
from vista.splat.inputs import RenderOutput, SplatInputs
from vista.splat.tiles import TileBins, bin_tiles
from vista.splat.value_checks import check_report, deferred_value_report, value_report

__all__ = ["RasterSettings", "RenderOutput", "fisher_diagonal", "rasterize"]

_CHUNK = splat_raster.FEATURE_CHUNK
TILE_SIZE = splat_project.TILE_SIZE

@dataclass(frozen=True)
class RasterSettings:
    """Which kernels `rasterize` and `fisher_diagonal` run. Every choice gives the same outputs and
    gradients up to float rounding; docs/performance.md says what each costs.

    Attributes:
        tiled_forward: forward kernels with one 256-thread block per image tile, Gaussians batched
            through shared memory and a per-block early stop (vista_kernels/splat_raster_tiled.py);
            False: one thread per pixel (splat_raster.py). Both give the t_final / last that the
            backward consumes. Used only where a block's threads cooperate (CUDA, or the CPU with
            wp.config.enable_cpu_blocks); elsewhere the per-pixel kernels run.
        tiled_backward: backward kernels (colour / depth / alpha, features, Fisher) with one
            256-thread block per tile: the list walked back to front in shared-memory batches, one
            atomic per Gaussian and component per block (vista_kernels/splat_backward_tiled.py);
            it follows either forward. Same cooperation rule, else `reduced_backward` applies. Off
            until it has passed the CUDA tests and been timed on a GPU (the CPU tests cover it with
            cooperative CPU blocks).
        reduced_backward: per-pixel backward kernels with a 32-lane block sum before each atomic
            (vista_kernels/splat_backward.py); False: one atomic per pixel.
        defer_checks: queue the value checks and read them back with the intersection count (one
            host sync per call on a GPU when the camera comes from the host); False: read them back
            at once, as the CPU does.
    """

    tiled_forward: bool = True
    tiled_backward: bool = False
    reduced_backward: bool = True
    defer_checks: bool = True


DEFAULT_SETTINGS = RasterSettings()


def _settings(settings) -> RasterSettings:
    if settings is None:
        return DEFAULT_SETTINGS
    if not isinstance(settings, RasterSettings):
        raise ValueError(f"settings: expected a RasterSettings, got {type(settings).__name__}")
    return settings


_stream = vista_device.torch_stream


_arr = vista_device.warp_view


def _camera(inp: SplatInputs) -> splat_project.SplatCamera:
    cam = splat_project.SplatCamera()
    view, k = inp.host_camera()
    cam.viewmat = wp.mat44(*view.reshape(-1).tolist())
    cam.fx, cam.fy, cam.cx, cam.cy = float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2])
    cam.width, cam.height = inp.width, inp.height
    cam.tiles_x = (inp.width + TILE_SIZE - 1) // TILE_SIZE
    cam.tiles_y = (inp.height + TILE_SIZE - 1) // TILE_SIZE
    cam.near, cam.far = inp.near, inp.far
    return cam


def _camera_position(inp: SplatInputs) -> wp.vec3:
    view, _ = inp.host_camera()
    centre = -(view[:3, :3].T @ view[:3, 3])
    return wp.vec3(*centre.tolist())


def prepare_inputs(*args, settings: RasterSettings = DEFAULT_SETTINGS, **kwargs) -> SplatInputs:
    """vista.splat.inputs.prepare_inputs with the value checks in one Warp kernel on a GPU
    (vista.splat.value_checks), deferred to the intersection count when `settings.defer_checks`."""
    deferred = deferred_value_report if settings.defer_checks else None
    return splat_inputs.prepare_inputs(*args, **kwargs, value_report=value_report, deferred_report=deferred)


def _check_pending(inp: SplatInputs) -> None:
    """Read back and check a deferred value report now (calls that sort nothing)."""
    if inp.pending_report is not None:
        check_report(inp.pending_report.cpu().double().numpy())
        inp.pending_report = None


class _ProjectGaussians(torch.autograd.Function):
    @staticmethod
    def forward(ctx, means, quats, scales, cam, device):
        n = means.shape[0]
        means2d = torch.empty(n, 2, device=device)
        conics = torch.empty(n, 3, device=device)
        depths = torch.empty(n, device=device)
        radii = torch.empty(n, dtype=torch.int32, device=device)
        counts = torch.empty(n, dtype=torch.int32, device=device)
        # The Warp views are reused by backward (their tensors are saved), halving view creation.
        views = [_arr(means, wp.vec3), _arr(quats, wp.vec4), _arr(scales, wp.vec3), _arr(conics, wp.vec3), _arr(radii)]
        with _stream(device):
            wp.launch(
                splat_project.project_gaussians,
                dim=n,
                inputs=[views[0], views[1], views[2], cam],
                outputs=[_arr(means2d, wp.vec2), views[3], _arr(depths), views[4], _arr(counts)],
                device=device,
            )
        ctx.save_for_backward(means, quats, scales, conics, radii)
        ctx.cam, ctx.device, ctx.views = cam, device, views
        ctx.mark_non_differentiable(radii, counts)
        return means2d, conics, depths, radii, counts

    @staticmethod
    def backward(ctx, v_means2d, v_conics, v_depths, _v_radii, _v_counts):
        means, quats, scales, conics, radii = ctx.saved_tensors
        device = ctx.device
        n = means.shape[0]
        v_means2d = torch.zeros(n, 2, device=device) if v_means2d is None else v_means2d.contiguous()
        v_conics = torch.zeros(n, 3, device=device) if v_conics is None else v_conics.contiguous()
        v_depths = torch.zeros(n, device=device) if v_depths is None else v_depths.contiguous()
        v_means = torch.zeros_like(means)
        v_quats = torch.zeros_like(quats)
        v_scales = torch.zeros_like(scales)
        with _stream(device):
            wp.launch(
                splat_project.project_gaussians_backward,
                dim=means.shape[0],
                inputs=[
                    *ctx.views[:3], ctx.cam, *ctx.views[3:], _arr(v_means2d, wp.vec2), _arr(v_conics, wp.vec3),
                    _arr(v_depths),
                ],
                outputs=[_arr(v_means, wp.vec3), _arr(v_quats, wp.vec4), _arr(v_scales, wp.vec3)],
                device=device,
            )
        return v_means, v_quats, v_scales, None, None


class _ShadeGaussians(torch.autograd.Function):
    @staticmethod
    def forward(ctx, means, sh, campos, degree, device):
        colors = torch.empty(means.shape[0], 3, device=device)
        with _stream(device):
            wp.launch(
                splat_sh.evaluate_sh_colors,
                dim=means.shape[0],
                inputs=[_arr(means, wp.vec3), _arr(sh, wp.vec3), campos, degree],
                outputs=[_arr(colors, wp.vec3)],
                device=device,
            )
        ctx.save_for_backward(means, sh)
        ctx.campos, ctx.degree, ctx.device = campos, degree, device
        return colors

    @staticmethod
    def backward(ctx, v_colors):
        means, sh = ctx.saved_tensors
        v_colors = v_colors.contiguous()
        v_sh = torch.zeros_like(sh)
        v_means = torch.zeros_like(means)
        with _stream(ctx.device):
            wp.launch(
                splat_sh.evaluate_sh_colors_backward,
                dim=means.shape[0],
                inputs=[_arr(means, wp.vec3), _arr(sh, wp.vec3), ctx.campos, ctx.degree, _arr(v_colors, wp.vec3)],
                outputs=[_arr(v_sh, wp.vec3), _arr(v_means, wp.vec3)],
                device=ctx.device,
            )
        return v_means, v_sh, None, None, None


def _raster_data(means2d, conics, colors, opacities, depths, background, bins: TileBins, width, height, tiles_x):
    data = splat_raster.RasterData()
    data.means2d = _arr(means2d, wp.vec2)
    data.conics = _arr(conics, wp.vec3)
    data.opacities = _arr(opacities)
    data.colors = _arr(colors, wp.vec3)
    data.depths = _arr(depths)
    data.gaussian_ids = _arr(bins.gaussian_ids)
    data.ranges = _arr(bins.ranges)
    data.background = _arr(background.reshape(1, 3), wp.vec3)
    data.width, data.height, data.tiles_x = width, height, tiles_x
    return data


def _cooperative_blocks(device: str) -> bool:
    """Whether a launch's block runs block_dim cooperating threads (CUDA; CPU fibers when enabled)."""
    return device.startswith("cuda") or wp.config.enable_cpu_blocks


def _tiled(settings: RasterSettings, device: str) -> bool:
    """Whether the forward runs the block-per-tile kernels (RasterSettings.tiled_forward)."""
    return settings.tiled_forward and _cooperative_blocks(device)


def _tiled_backward(settings: RasterSettings, device: str) -> bool:
    """Whether the backward runs the block-per-tile kernels (RasterSettings.tiled_backward)."""
    return settings.tiled_backward and _cooperative_blocks(device)


def _launch_tiled_backward(kernel, dim, inputs, outputs, device):
    """One of splat_backward_tiled's kernels, whose reduction needs all 256 lanes of a block."""
    if not _cooperative_blocks(device):
        raise RuntimeError(
            f"the tiled backward kernels need cooperating 256-thread blocks: CUDA, or wp.config.enable_cpu_blocks "
            f"on the CPU (device {device!r})"
        )
    wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=device, block_dim=splat_backward_tiled.BLOCK_DIM)


def _launch_features_backward_tiled(data, features, v_feats, t_final, last, g_features, v_gauss, n_tiles, device):
    """Feature gradients [N, F] and their alpha path into v_gauss [N, 10], one block per (group, tile)."""
    chunks = features.shape[1] // _CHUNK
    per_group, kernel = next(g for g in splat_backward_tiled.FEATURE_GROUPS if chunks % g[0] == 0)
    fc = splat_backward_tiled.TiledFeatureCotangents()
    fc.features, fc.v_out, fc.t_final, fc.last = _arr(features), _arr(v_feats), _arr(t_final), _arr(last)
    _launch_tiled_backward(
        kernel, (chunks // per_group, n_tiles, splat_raster.TILE_PIXELS), [data, fc], [_arr(g_features), _arr(v_gauss)],
        device,
    )


def _launch_forward(data, rgb, depth, t_final, last, n_tiles, device, tiled: bool):
    """rgb / depth / t_final / last of every pixel; tiled: the block-per-tile kernel (see _tiled)."""
    outputs = [_arr(rgb, wp.vec3), _arr(depth), _arr(t_final), _arr(last)]
    if tiled:
        wp.launch(
            splat_raster_tiled.rasterize_pixels_tiled, dim=(n_tiles, splat_raster.TILE_PIXELS), inputs=[data],
            outputs=outputs, device=device, block_dim=splat_raster_tiled.BLOCK_DIM,
        )
    else:
        wp.launch(
            splat_raster.rasterize_pixels, dim=n_tiles * splat_raster.TILE_PIXELS, inputs=[data], outputs=outputs,
            device=device,
        )


def _launch_features(data, features, last, feats, n_tiles, device, tiled: bool):
    """The [H, W, F] feature image (F a multiple of 16) over the lists `last` bounds."""
    chunks = features.shape[1] // _CHUNK
    if tiled:
        per_group, kernel, group = next(g for g in splat_raster_tiled.FEATURE_GROUPS if chunks % g[0] == 0)
        width = per_group * _CHUNK
        out = _arr(feats.view(*feats.shape[:-1], feats.shape[-1] // width, width), group)
        wp.launch(
            kernel, dim=(chunks // per_group, n_tiles, splat_raster.TILE_PIXELS),
            inputs=[data, _arr(features), _arr(last)], outputs=[out], device=device,
            block_dim=splat_raster_tiled.BLOCK_DIM,
        )
    else:
        wp.launch(
            splat_raster.rasterize_features, dim=(n_tiles * splat_raster.TILE_PIXELS, chunks),
            inputs=[data, _chunks(features), _arr(last)], outputs=[_chunks(feats)], device=device,
        )


def _chunks(tensor: torch.Tensor):
    """Warp view of a [..., F] tensor (F a multiple of 16) as [..., F / 16] FeatureChunk."""
    return _arr(tensor.view(*tensor.shape[:-1], tensor.shape[-1] // _CHUNK, _CHUNK), splat_raster.FeatureChunk)


class _RasterizeTiles(torch.autograd.Function):
    @staticmethod
    def forward(ctx, means2d, conics, colors, opacities, depths, features, background, bins, cam, device, settings):
        h, w = cam.height, cam.width
        data = _raster_data(means2d, conics, colors, opacities, depths, background, bins, w, h, cam.tiles_x)
        rgb = torch.empty(h, w, 3, device=device)
        depth = torch.empty(h, w, device=device)
        t_final = torch.empty(h, w, device=device)
        last = torch.empty(h, w, dtype=torch.int32, device=device)
        feats = None
        tiled = _tiled(settings, device)
        with _stream(device):
            _launch_forward(data, rgb, depth, t_final, last, bins.n_tiles, device, tiled)
            if features is not None:
                feats = torch.empty(h, w, features.shape[1], device=device)
                _launch_features(data, features, last, feats, bins.n_tiles, device, tiled)
        ctx.save_for_backward(means2d, conics, colors, opacities, depths, features, background, t_final, last)
        ctx.bins, ctx.cam, ctx.device, ctx.data = bins, cam, device, data  # data's tensors are saved
        ctx.settings = settings
        return rgb, depth, 1.0 - t_final, feats

    @staticmethod
    def backward(ctx, v_rgb, v_depth, v_alpha, v_feats):
        means2d, conics, colors, opacities, depths, features, background, t_final, last = ctx.saved_tensors
        bins, cam, device = ctx.bins, ctx.cam, ctx.device
        h, w = cam.height, cam.width
        n = means2d.shape[0]
        cot = splat_backward.PixelCotangents()
        cot.t_final, cot.last = _arr(t_final), _arr(last)
        # Locals keep the (possibly new) contiguous tensors alive while Warp views them.
        v_rgb_c = torch.zeros(h, w, 3, device=device) if v_rgb is None else v_rgb.contiguous()
        v_depth_c = torch.zeros(h, w, device=device) if v_depth is None else v_depth.contiguous()
        v_alpha_c = torch.zeros(h, w, device=device) if v_alpha is None else v_alpha.contiguous()
        cot.v_rgb, cot.v_depth, cot.v_alpha = _arr(v_rgb_c, wp.vec3), _arr(v_depth_c), _arr(v_alpha_c)
        v_gauss = torch.zeros(n, 10, device=device)
        data = ctx.data
        threads = bins.n_tiles * splat_raster.TILE_PIXELS
        g_features = None
        reduced = ctx.settings.reduced_backward
        tiled = _tiled_backward(ctx.settings, device)
        block = {"block_dim": splat_backward.REDUCE_LANES} if reduced else {}
        with _stream(device):
            if v_rgb is not None or v_depth is not None or v_alpha is not None:  # else: a features-only loss
                if tiled:
                    _launch_tiled_backward(
                        splat_backward_tiled.rasterize_pixels_backward_tiled,
                        (bins.n_tiles, splat_raster.TILE_PIXELS), [data, cot], [_arr(v_gauss)], device,
                    )
                else:
                    wp.launch(
                        splat_backward.rasterize_pixels_backward_reduced if reduced
                        else splat_backward.rasterize_pixels_backward_atomic,
                        dim=threads,
                        inputs=[data, cot],
                        outputs=[_arr(v_gauss, splat_backward.GaussianGrad)],
                        device=device,
                        **block,
                    )
            if features is not None:
                g_features = torch.zeros_like(features)
                if v_feats is not None and tiled:
                    v_feats_c = v_feats.contiguous()
                    _launch_features_backward_tiled(
                        data, features, v_feats_c, t_final, last, g_features, v_gauss, bins.n_tiles, device
                    )
                elif v_feats is not None:
                    fc = splat_backward.FeatureCotangents()
                    v_feats_c = v_feats.contiguous()
                    fc.features, fc.v_out = _chunks(features), _chunks(v_feats_c)
                    fc.t_final, fc.last = cot.t_final, cot.last
                    chunks = features.shape[1] // _CHUNK
                    wp.launch(
                        splat_backward.rasterize_features_backward_reduced if reduced
                        else splat_backward.rasterize_features_backward_atomic,
                        dim=(chunks, threads) if reduced else (threads, chunks),
                        inputs=[data, fc],
                        outputs=[_chunks(g_features.view(-1)), _arr(v_gauss, splat_backward.GaussianGrad)],
                        device=device,
                        **block,
                    )
        g_background = None
        if v_rgb is not None:
            g_background = (t_final[..., None] * v_rgb).sum(dim=(0, 1))
        return (
            v_gauss[:, 0:2], v_gauss[:, 2:5], v_gauss[:, 6:9], v_gauss[:, 5], v_gauss[:, 9], g_features,
            g_background, None, None, None, None,
        )


def rasterize(
    means,
    quats,
    scales,
    opacities,
    colors,
    cameras,
    *,
    sh_degree=None,
    features=None,
    background=None,
    near=0.01,
    far=1e10,
    device=None,
    settings: RasterSettings | None = None,
) -> RenderOutput:
    """Render one camera with the Warp tile rasterizer.

    Args:
        means: [N, 3] world positions (metres).
        quats: [N, 4] rotations (w, x, y, z), any non-zero norm.
        scales: [N, 3] standard deviations along the local axes (metres, positive; not logs).
        opacities: [N] in [0, 1] (not logits).
        colors: [N, 3] RGB, or SH coefficients [N, K, 3] (K = 1, 4, 9 or 16 or sh_degree given).
        cameras: one camera, a vista.cameras.Cameras of length 1 (K, rigid OpenCV c2w, image size
            in pixels: any size, tiles at the border are partial).
        sh_degree: SH degree 0..3 when colors is [N, K, 3] (default: sqrt(K) - 1).
        features: [N, F] per-Gaussian features (any F >= 1), composited with the colour weights.
        background: [3] colour behind the Gaussians (default black).
        near, far: clip distances along the camera z axis (metres).
        device: "cpu" / "cuda:0" (default: the device of `means`, else vista.device.default()).
        settings: which kernels run (RasterSettings; default RasterSettings()).
    Returns:
        RenderOutput: rgb [H, W, 3], depth [H, W] (sum_i w_i z_i), alpha [H, W],
        features [H, W, F] or None, means2d [N, 2], radii [N] int32. Differentiable w.r.t.
        means, quats, scales, opacities, colors, features and background.
    Raises:
        ValueError naming the argument for wrong shapes, NaN / inf, invalid ranges, not one
        camera or a non-rigid pose.
    """
    settings = _settings(settings)
    inp = prepare_inputs(
        means, quats, scales, opacities, colors, cameras, sh_degree=sh_degree,
        features=features, background=background, near=near, far=far, device=device, settings=settings,
    )
    return _render(inp, settings)


def _render(inp: SplatInputs, settings: RasterSettings) -> RenderOutput:
    device = vista_device.resolve(inp.device)  # also initialises Warp
    n = inp.means.shape[0]
    h, w = inp.height, inp.width
    n_feat = None if inp.features is None else inp.features.shape[1]
    if n == 0:
        _check_pending(inp)
        rgb = inp.background.expand(h, w, 3) + torch.zeros(h, w, 3, device=device)
        feats = None if n_feat is None else torch.zeros(h, w, n_feat, device=device)
        return RenderOutput(
            rgb, torch.zeros(h, w, device=device), torch.zeros(h, w, device=device), feats,
            torch.zeros(0, 2, device=device), torch.zeros(0, dtype=torch.int32, device=device),
        )
    with _stream(device):
        return _render_on_stream(inp, device, n, h, w, n_feat, settings)


def _render_on_stream(inp: SplatInputs, device: str, n: int, h: int, w: int, n_feat: int | None,
                      settings: RasterSettings) -> RenderOutput:
    cam = _camera(inp)
    means2d, conics, depths, radii, counts = _ProjectGaussians.apply(inp.means, inp.quats, inp.scales, cam, device)
    if inp.sh_degree is None:
        colors = inp.colors
    else:
        colors = _ShadeGaussians.apply(inp.means, inp.colors, _camera_position(inp), inp.sh_degree, device)
    bins = bin_tiles(means2d.detach(), radii, depths.detach(), counts, cam, device, inp.pending_report)
    inp.pending_report = None
    features = inp.features if n_feat else None  # F = 0 renders an empty [H, W, 0] image
    if features is not None and n_feat % _CHUNK:
        features = torch.nn.functional.pad(features, (0, _CHUNK - n_feat % _CHUNK))
    rgb, depth, alpha, feats = _RasterizeTiles.apply(
        means2d, conics, colors, inp.opacities, depths, features, inp.background, bins, cam, device, settings
    )
    if n_feat == 0:
        feats = torch.zeros(h, w, 0, device=device)
    elif feats is not None and feats.shape[-1] != n_feat:
        feats = feats[..., :n_feat]
    return RenderOutput(rgb, depth, alpha, feats, means2d, radii)


def fisher_diagonal(
    means,
    quats,
    scales,
    opacities,
    colors,
    cameras,
    *,
    sh_degree=None,
    features=None,
    background=None,
    near=0.01,
    far=1e10,
    wrt="inputs",
    device=None,
    settings: RasterSettings | None = None,
) -> dict[str, torch.Tensor]:
    """FisherRF diagonal of one camera: H_j = sum_p (d sum_c rgb[p, c] / d theta_j)^2.

    Same arguments as `rasterize` (settings included; features are accepted and ignored: the Fisher information is
    that of the colour image), plus:
        wrt: "inputs" -> derivatives w.r.t. the arguments as given (scales, opacities);
            "training" -> w.r.t. log-scales and opacity logits, the usual training
            parameters (FisherRF's choice): H_log_s = s^2 H_s and H_logit = (o (1 - o))^2 H_o,
            exact for a diagonal since each is a per-element chain-rule factor.
    Returns:
        dict of tensors on the device: means [N, 3], quats [N, 4] (w.r.t. the raw, unnormalised
        quaternion), scales [N, 3], opacities [N], and colors [N, 3] for RGB input or sh [N, K, 3]
        for SH input. Not differentiable (computed under no_grad).
    """
    if wrt not in ("inputs", "training"):
        raise ValueError(f"wrt: expected 'inputs' or 'training', got {wrt!r}")
    settings = _settings(settings)
    inp = prepare_inputs(
        means, quats, scales, opacities, colors, cameras, sh_degree=sh_degree,
        features=None, background=background, near=near, far=far, device=device, settings=settings,
    )
    device = vista_device.resolve(inp.device)
    with torch.no_grad():
        return _fisher(inp, device, wrt, settings)


def _fisher(inp: SplatInputs, device: str, wrt: str, settings: RasterSettings) -> dict[str, torch.Tensor]:
    n = inp.means.shape[0]
    means, quats, scales = inp.means.detach(), inp.quats.detach(), inp.scales.detach()
    opacities, colors = inp.opacities.detach(), inp.colors.detach()
    out = {
        "means": torch.zeros(n, 3, device=device),
        "quats": torch.zeros(n, 4, device=device),
        "scales": torch.zeros(n, 3, device=device),
        "opacities": torch.zeros(n, device=device),
    }
    color_key = "colors" if inp.sh_degree is None else "sh"
    out[color_key] = torch.zeros_like(colors)
    if n == 0:
        _check_pending(inp)
        return out
    cam = _camera(inp)
    means2d, conics, depths, radii, counts = _ProjectGaussians.apply(means, quats, scales, cam, device)
    campos = _camera_position(inp)
    if inp.sh_degree is None:
        view_colors, degree, sh = colors, -1, colors[:, None, :]
    else:
        degree, sh = inp.sh_degree, colors
        view_colors = _ShadeGaussians.apply(means, sh, campos, degree, device)
    bins = bin_tiles(means2d, radii, depths, counts, cam, device, inp.pending_report)
    inp.pending_report = None
    h, w = inp.height, inp.width
    data = _raster_data(
        means2d, conics, view_colors, opacities, depths, inp.background.detach(), bins, w, h, cam.tiles_x
    )
    threads = bins.n_tiles * splat_raster.TILE_PIXELS
    rgb = torch.empty(h, w, 3, device=device)
    depth = torch.empty(h, w, device=device)
    t_final = torch.empty(h, w, device=device)
    last = torch.empty(h, w, dtype=torch.int32, device=device)
    # torch owns the scratch (its allocator, its stream): Warp views it zero-copy.
    jac_tensors = [torch.zeros(n, 8, 3, device=device), torch.zeros(n, 3, 4, device=device),
                   torch.zeros(n, 3, 3, device=device)]  # kept referenced while Warp views them
    jac = splat_fisher.FisherJacobians()
    jac.mean = _arr(jac_tensors[0], splat_fisher.Mat83)
    jac.quat = _arr(jac_tensors[1], splat_fisher.Mat34)
    jac.scale = _arr(jac_tensors[2], wp.mat33)
    sums = torch.zeros(n, 14, device=device)
    with _stream(device):
        _launch_forward(data, rgb, depth, t_final, last, bins.n_tiles, device, _tiled(settings, device))
        wp.launch(
            splat_fisher.compute_fisher_jacobians,
            dim=n,
            inputs=[
                _arr(means, wp.vec3), _arr(quats, wp.vec4), _arr(scales, wp.vec3), cam, _arr(conics, wp.vec3),
                _arr(radii), _arr(sh, wp.vec3), campos, degree,
            ],
            outputs=[jac],
            device=device,
        )
        if _tiled_backward(settings, device):
            _launch_tiled_backward(
                splat_backward_tiled.accumulate_fisher_tiled, (bins.n_tiles, splat_raster.TILE_PIXELS),
                [data, _arr(t_final), _arr(last), jac], [_arr(sums)], device,
            )
        else:
            wp.launch(
                splat_fisher.accumulate_fisher,
                dim=threads,
                inputs=[data, _arr(t_final), _arr(last), jac],
                outputs=[_arr(sums, splat_fisher.FisherGrad)],
                device=device,
                block_dim=splat_backward.REDUCE_LANES,
            )
        out["means"], out["quats"], out["scales"] = (sums[:, a:b].contiguous() for a, b in ((0, 3), (3, 7), (7, 10)))
        out["opacities"], color_sums = sums[:, 10].contiguous(), sums[:, 11:14].contiguous()
        if color_key == "colors":
            out["colors"] = color_sums
        if color_key == "sh":
            wp.launch(
                splat_fisher.expand_fisher_sh,
                dim=n,
                inputs=[_arr(means, wp.vec3), _arr(sh, wp.vec3), campos, degree, _arr(color_sums, wp.vec3)],
                outputs=[_arr(out["sh"], wp.vec3)],
                device=device,
            )
    if wrt == "training":
        out["scales"] = out["scales"] * scales * scales
        out["opacities"] = out["opacities"] * (opacities * (1.0 - opacities)) ** 2
    return out
