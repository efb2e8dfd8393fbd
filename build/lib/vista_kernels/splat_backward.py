"""Hand-written backward of the tile compositing (vista_kernels/splat_raster.py).

Each pixel walks its composited list back to front from the final transmittance, recovering
T_i = T_{i+1} / (1 - alpha_i) (alpha <= 0.99, so the division is safe), and keeps the colour /
depth / feature mass S behind the current Gaussian, which gives
d out / d alpha_i = c_i T_i - S_i / (1 - alpha_i). The alpha gradient is chained to opacity,
conic and 2D mean (zero where the 0.99 cap is active, like torch.clamp_max). The background
gradient sum_p T_final v_rgb is a dense reduction done by the caller in torch.

Per-Gaussian gradients are packed in one GaussianGrad (10 floats: mean2d x, y, conic a, b, c,
opacity, colour r, g, b, depth) so one add carries all of them. Two variants of each kernel:

- `*_reduced` (default): launched with block_dim = REDUCE_LANES (32 threads: one GPU warp,
  16 x 2 pixels of one tile). The lanes walk the tile's list together down from the largest
  `last` of the block; each lane's contribution (zero where it does not composite the
  Gaussian) is summed over the block with wp.tile_sum and added once with wp.tile_atomic_add,
  so a Gaussian covering many pixels costs one atomic per 32 pixels instead of 32 (gsplat's
  warp reduction before atomics). Only whole-tile operations are used, so the kernel is
  correct for any block size: on CPU Warp runs it with block_dim 1 (or with cooperative
  fibers when wp.config.enable_cpu_blocks is set, which the tests use to check the
  32-lane path on CPU).
- `*_atomic`: one atomic add per pixel and Gaussian; the simple reference path.
"""

import warp as wp

from vista_kernels.splat_raster import ALPHA_MAX, FeatureChunk, RasterData, gaussian_alpha, thread_pixel

REDUCE_LANES = 32

GaussianGrad = wp.types.vector(length=10, dtype=wp.float32)


@wp.func
def alpha_vjp(data: RasterData, g: int, vis: float, dx: float, dy: float, v_alpha: float):
    """(v_mean2d, v_conic, v_opacity) of alpha = min(0.99, o exp(-sigma)) at offset (dx, dy)."""
    o = data.opacities[g]
    v_o = float(0.0)
    v_sigma = float(0.0)
    if o * vis <= ALPHA_MAX:
        v_o = vis * v_alpha
        v_sigma = -o * vis * v_alpha
    con = data.conics[g]
    v_conic = wp.vec3(0.5 * dx * dx * v_sigma, dx * dy * v_sigma, 0.5 * dy * dy * v_sigma)
    v_mean2d = v_sigma * wp.vec2(con[0] * dx + con[1] * dy, con[1] * dx + con[2] * dy)
    return v_mean2d, v_conic, v_o


@wp.func
def pack_grad(v_mean2d: wp.vec2, v_conic: wp.vec3, v_o: float, v_color: wp.vec3, v_depth: float) -> GaussianGrad:
    return GaussianGrad(
        v_mean2d[0], v_mean2d[1], v_conic[0], v_conic[1], v_conic[2], v_o, v_color[0], v_color[1], v_color[2],
        v_depth,
    )


@wp.struct
class PixelCotangents:
    """Cotangents of the rgb / depth / alpha images and the forward's per-pixel state."""

    t_final: wp.array2d(dtype=float)
    last: wp.array2d(dtype=wp.int32)
    v_rgb: wp.array2d(dtype=wp.vec3)
    v_depth: wp.array2d(dtype=float)
    v_alpha: wp.array2d(dtype=float)


@wp.func
def pixel_contribution(
    data: RasterData, g: int, px: float, py: float, trans: float, t_end: float, vc: wp.vec3, vd: float,
    va: float, s_rgb: wp.vec3, s_depth: float,
):
    """One Gaussian's gradient at a pixel, walking back to front.

    Returns (used, packed gradient, transmittance before it, updated S_rgb, updated S_depth).
    """
    alpha, vis, dx, dy, used = gaussian_alpha(data, g, px, py)
    grad = GaussianGrad()
    if used:
        ra = 1.0 / (1.0 - alpha)
        trans = trans * ra
        w = alpha * trans
        c = data.colors[g]
        z = data.depths[g]
        v_alpha = wp.dot(vc, c * trans - s_rgb * ra) + vd * (z * trans - s_depth * ra) + va * t_end * ra
        v_mean2d, v_conic, v_o = alpha_vjp(data, g, vis, dx, dy, v_alpha)
        grad = pack_grad(v_mean2d, v_conic, v_o, w * vc, w * vd)
        s_rgb = s_rgb + w * c
        s_depth = s_depth + w * z
    return used, grad, trans, s_rgb, s_depth


@wp.kernel
def rasterize_pixels_backward_atomic(
    data: RasterData,
    cot: PixelCotangents,
    v_gauss: wp.array(dtype=GaussianGrad),
):
    """Gradients of rgb, depth and alpha w.r.t. the per-Gaussian inputs, one atomic per pair.

    Launch dim: tiles * 256 (any block size). Inputs: data, cot ([H, W] arrays). Output:
    v_gauss [N] GaussianGrad, accumulated (zero-initialised by the caller).
    """
    tile, row, col = thread_pixel(data, wp.tid())
    if row >= data.height or col >= data.width:
        return
    px = float(col) + 0.5
    py = float(row) + 0.5
    start = data.ranges[tile, 0]
    stop = cot.last[row, col]
    t_end = cot.t_final[row, col]
    trans = t_end
    vc = cot.v_rgb[row, col]
    vd = cot.v_depth[row, col]
    va = cot.v_alpha[row, col]
    s_rgb = t_end * data.background[0]
    s_depth = float(0.0)
    for k in range(stop - 1, start - 1, -1):
        g = data.gaussian_ids[k]
        used, grad, trans, s_rgb, s_depth = pixel_contribution(
            data, g, px, py, trans, t_end, vc, vd, va, s_rgb, s_depth
        )
        if used:
            wp.atomic_add(v_gauss, g, grad)


@wp.kernel
def rasterize_pixels_backward_reduced(
    data: RasterData,
    cot: PixelCotangents,
    v_gauss: wp.array(dtype=GaussianGrad),
):
    """As rasterize_pixels_backward_atomic, with a block-wide sum before each atomic.

    Launch dim: tiles * 256 with block_dim = REDUCE_LANES (a divisor of 256, so a block never
    straddles two image tiles). Every thread reaches the tile operations: pixels outside the
    image and lanes past their own list contribute zeros.
    """
    tile, row, col = thread_pixel(data, wp.tid())
    inside = row < data.height and col < data.width
    px = float(col) + 0.5
    py = float(row) + 0.5
    start = data.ranges[tile, 0]
    stop = start
    t_end = float(1.0)
    vc = wp.vec3(0.0)
    vd = float(0.0)
    va = float(0.0)
    if inside:
        stop = cot.last[row, col]
        t_end = cot.t_final[row, col]
        vc = cot.v_rgb[row, col]
        vd = cot.v_depth[row, col]
        va = cot.v_alpha[row, col]
    trans = t_end
    s_rgb = t_end * data.background[0]
    s_depth = float(0.0)
    block_stop = wp.tile_max(wp.tile(stop))[0]
    for k in range(block_stop - 1, start - 1, -1):
        g = data.gaussian_ids[k]
        grad = GaussianGrad()
        hit = int(0)
        if k < stop:
            used, grad, trans, s_rgb, s_depth = pixel_contribution(
                data, g, px, py, trans, t_end, vc, vd, va, s_rgb, s_depth
            )
            if used:
                hit = 1
        # A cheap integer vote first: most list entries touch none of a block's 32 pixels.
        if wp.tile_max(wp.tile(hit))[0] > 0:  # uniform over the block
            wp.tile_atomic_add(v_gauss, wp.tile_sum(wp.tile(grad, preserve_type=True)), offset=(g,))


@wp.struct
class FeatureCotangents:
    """Features, their image cotangent and the forward's per-pixel state (C = F / 16 chunks)."""

    features: wp.array2d(dtype=FeatureChunk)
    v_out: wp.array3d(dtype=FeatureChunk)
    t_final: wp.array2d(dtype=float)
    last: wp.array2d(dtype=wp.int32)


@wp.func
def feature_contribution(
    data: RasterData, fc: FeatureCotangents, g: int, chunk: int, px: float, py: float, trans: float,
    vf: FeatureChunk, s_feat: FeatureChunk,
):
    """One Gaussian's feature-chunk gradient at a pixel, back to front.

    Returns (used, alpha-path gradient packed as GaussianGrad, feature gradient, transmittance
    before it, updated S_feat).
    """
    alpha, vis, dx, dy, used = gaussian_alpha(data, g, px, py)
    grad = GaussianGrad()
    v_feat = FeatureChunk()
    if used:
        ra = 1.0 / (1.0 - alpha)
        trans = trans * ra
        w = alpha * trans
        f = fc.features[g, chunk]
        v_alpha = wp.dot(vf, trans * f - ra * s_feat)
        v_mean2d, v_conic, v_o = alpha_vjp(data, g, vis, dx, dy, v_alpha)
        grad = pack_grad(v_mean2d, v_conic, v_o, wp.vec3(0.0), 0.0)
        v_feat = w * vf
        s_feat = s_feat + w * f
    return used, grad, v_feat, trans, s_feat


@wp.kernel
def rasterize_features_backward_atomic(
    data: RasterData,
    fc: FeatureCotangents,
    v_features: wp.array(dtype=FeatureChunk),
    v_gauss: wp.array(dtype=GaussianGrad),
):
    """Gradients of the feature image, FEATURE_CHUNK channels per thread, atomics per pair.

    Launch dim: (tiles * 256, C). Inputs: data, fc. Outputs (accumulated, zero-initialised):
    v_features [N * C] FeatureChunk (the [N, F] gradient flattened), and the alpha path of these channels added to v_gauss [N].
    """
    tid, chunk = wp.tid()
    tile, row, col = thread_pixel(data, tid)
    if row >= data.height or col >= data.width:
        return
    px = float(col) + 0.5
    py = float(row) + 0.5
    start = data.ranges[tile, 0]
    stop = fc.last[row, col]
    trans = fc.t_final[row, col]
    vf = fc.v_out[row, col, chunk]
    s_feat = FeatureChunk()
    for k in range(stop - 1, start - 1, -1):
        g = data.gaussian_ids[k]
        used, grad, v_feat, trans, s_feat = feature_contribution(data, fc, g, chunk, px, py, trans, vf, s_feat)
        if used:
            wp.atomic_add(v_features, g * fc.features.shape[1] + chunk, v_feat)
            wp.atomic_add(v_gauss, g, grad)


@wp.kernel
def rasterize_features_backward_reduced(
    data: RasterData,
    fc: FeatureCotangents,
    v_features: wp.array(dtype=FeatureChunk),
    v_gauss: wp.array(dtype=GaussianGrad),
):
    """As rasterize_features_backward_atomic, with block-wide sums before the atomics.

    Launch dim: (C, tiles * 256) (chunk first: the last dimension varies fastest, so a block of
    REDUCE_LANES threads covers 32 pixels of one tile and one chunk), block_dim = REDUCE_LANES.
    """
    chunk, tid = wp.tid()
    tile, row, col = thread_pixel(data, tid)
    inside = row < data.height and col < data.width
    px = float(col) + 0.5
    py = float(row) + 0.5
    start = data.ranges[tile, 0]
    stop = start
    trans = float(1.0)
    vf = FeatureChunk()
    if inside:
        stop = fc.last[row, col]
        trans = fc.t_final[row, col]
        vf = fc.v_out[row, col, chunk]
    s_feat = FeatureChunk()
    block_stop = wp.tile_max(wp.tile(stop))[0]
    for k in range(block_stop - 1, start - 1, -1):
        g = data.gaussian_ids[k]
        grad = GaussianGrad()
        v_feat = FeatureChunk()
        hit = int(0)
        if k < stop:
            used, grad, v_feat, trans, s_feat = feature_contribution(
                data, fc, g, chunk, px, py, trans, vf, s_feat
            )
            if used:
                hit = 1
        if wp.tile_max(wp.tile(hit))[0] > 0:  # uniform over the block
            wp.tile_atomic_add(v_gauss, wp.tile_sum(wp.tile(grad, preserve_type=True)), offset=(g,))
            offset = g * fc.features.shape[1] + chunk
            wp.tile_atomic_add(v_features, wp.tile_sum(wp.tile(v_feat, preserve_type=True)), offset=(offset,))
