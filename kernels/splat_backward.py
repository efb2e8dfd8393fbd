"""Hand-written backward of the tile compositing (kernels/splat_raster.py).

Each pixel walks its composited list back to front from the final transmittance, recovering
T_i = T_{i+1} / (1 - alpha_i) (alpha <= 0.99, so the division is safe), and keeps the colour /
depth / feature mass S behind the current Gaussian, which gives
d out / d alpha_i = c_i T_i - S_i / (1 - alpha_i). The alpha gradient is chained to opacity,
conic and 2D mean (zero where the 0.99 cap is active, like torch.clamp_max). Per-Gaussian
gradients are accumulated with wp.atomic_add (one add per pixel and Gaussian); the background
gradient sum_p T_final v_rgb is a dense reduction done by the caller in torch.
"""

import warp as wp

from kernels.splat_raster import ALPHA_MAX, FEATURE_CHUNK, FeatureChunk, RasterData, gaussian_alpha, thread_pixel


@wp.struct
class RasterGrads:
    """Gradients w.r.t. the per-Gaussian rasterizer inputs (accumulated atomically)."""

    v_means2d: wp.array(dtype=wp.vec2)
    v_conics: wp.array(dtype=wp.vec3)
    v_opacities: wp.array(dtype=float)
    v_colors: wp.array(dtype=wp.vec3)
    v_depths: wp.array(dtype=float)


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


@wp.kernel
def rasterize_pixels_backward(
    data: RasterData,
    background: wp.vec3,
    t_final: wp.array2d(dtype=float),
    last: wp.array2d(dtype=wp.int32),
    v_rgb: wp.array2d(dtype=wp.vec3),
    v_depth: wp.array2d(dtype=float),
    v_alpha_out: wp.array2d(dtype=float),
    grads: RasterGrads,
):
    """Gradients of rgb, depth and alpha images w.r.t. the per-Gaussian inputs.

    Launch dim: tiles * 256. Inputs: data, background, t_final / last [H, W] from
    rasterize_pixels, cotangents v_rgb [H, W] vec3, v_depth [H, W], v_alpha_out [H, W].
    Outputs: grads (every array [N], accumulated with atomics; zero-initialised by the caller).
    """
    tile, row, col = thread_pixel(data, wp.tid())
    if row >= data.height or col >= data.width:
        return
    px = float(col) + 0.5
    py = float(row) + 0.5
    start = data.ranges[tile, 0]
    stop = last[row, col]
    t_end = t_final[row, col]
    trans = t_end
    vc = v_rgb[row, col]
    vd = v_depth[row, col]
    va = v_alpha_out[row, col]
    s_rgb = t_end * background
    s_depth = float(0.0)
    for k in range(stop - 1, start - 1, -1):
        g = data.gaussian_ids[k]
        alpha, vis, dx, dy, used = gaussian_alpha(data, g, px, py)
        if used:
            ra = 1.0 / (1.0 - alpha)
            trans = trans * ra
            w = alpha * trans
            c = data.colors[g]
            z = data.depths[g]
            v_alpha = wp.dot(vc, c * trans - s_rgb * ra) + vd * (z * trans - s_depth * ra) + va * t_end * ra
            v_mean2d, v_conic, v_o = alpha_vjp(data, g, vis, dx, dy, v_alpha)
            wp.atomic_add(grads.v_colors, g, w * vc)
            wp.atomic_add(grads.v_depths, g, w * vd)
            wp.atomic_add(grads.v_opacities, g, v_o)
            wp.atomic_add(grads.v_conics, g, v_conic)
            wp.atomic_add(grads.v_means2d, g, v_mean2d)
            s_rgb += w * c
            s_depth += w * z


@wp.kernel
def rasterize_features_backward(
    data: RasterData,
    features: wp.array2d(dtype=float),
    t_final: wp.array2d(dtype=float),
    last: wp.array2d(dtype=wp.int32),
    v_out: wp.array3d(dtype=float),
    v_features: wp.array2d(dtype=float),
    grads: RasterGrads,
):
    """Gradients of the feature image, FEATURE_CHUNK channels per thread.

    Launch dim: (tiles * 256, F / FEATURE_CHUNK). Inputs: data, features [N, F], t_final /
    last [H, W], cotangent v_out [H, W, F]. Outputs (atomic, zero-initialised): v_features
    [N, F], and the alpha path of these channels added to grads.v_means2d / v_conics /
    v_opacities.
    """
    tid, chunk = wp.tid()
    tile, row, col = thread_pixel(data, tid)
    if row >= data.height or col >= data.width:
        return
    px = float(col) + 0.5
    py = float(row) + 0.5
    c0 = chunk * FEATURE_CHUNK
    start = data.ranges[tile, 0]
    stop = last[row, col]
    trans = t_final[row, col]
    vf = FeatureChunk()
    for c in range(wp.static(FEATURE_CHUNK)):
        vf[c] = v_out[row, col, c0 + c]
    s_feat = FeatureChunk()
    for k in range(stop - 1, start - 1, -1):
        g = data.gaussian_ids[k]
        alpha, vis, dx, dy, used = gaussian_alpha(data, g, px, py)
        if used:
            ra = 1.0 / (1.0 - alpha)
            trans = trans * ra
            w = alpha * trans
            v_alpha = float(0.0)
            for c in range(wp.static(FEATURE_CHUNK)):
                f = features[g, c0 + c]
                v_alpha += vf[c] * (f * trans - s_feat[c] * ra)
                wp.atomic_add(v_features, g, c0 + c, w * vf[c])
                s_feat[c] = s_feat[c] + w * f
            v_mean2d, v_conic, v_o = alpha_vjp(data, g, vis, dx, dy, v_alpha)
            wp.atomic_add(grads.v_opacities, g, v_o)
            wp.atomic_add(grads.v_conics, g, v_conic)
            wp.atomic_add(grads.v_means2d, g, v_mean2d)
