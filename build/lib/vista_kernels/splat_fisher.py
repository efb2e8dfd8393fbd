"""FisherRF diagonal of the rendered colour: H_j = sum_p (d sum_c rgb[p, c] / d theta_j)^2.

Squaring must happen after chaining each pixel's gradient to the parameter (the 3D mean's
per-pixel gradient is J^T times that pixel's 2D gradient), so the pass is:
1. compute_fisher_jacobians (per Gaussian): the projection's Jacobians, obtained by applying the
   hand-written VJP (vista_kernels/splat_project.project_vjp, linear in its cotangents) to unit
   cotangents: d(mean2d, conic, colour) / d mean (8 x 3), d conic / d quat (3 x 4), d conic /
   d scale (3 x 3).
2. accumulate_fisher (per pixel): back to front as in the backward with v_rgb = (1, 1, 1),
   each pixel's screen-space gradient of each Gaussian is multiplied by these Jacobians and
   squared; the squares of a 32-pixel block are summed (wp.tile_sum) and added with one
   atomic, as in vista_kernels/splat_backward.rasterize_pixels_backward_reduced.
3. expand_fisher_sh (per Gaussian): SH coefficient k of channel c has per-pixel gradient
   basis_k(d) * mask_c * v_colour_c, and basis_k and the clamp mask are per-Gaussian
   constants, so sum_p of its square is basis_k^2 mask_c sum_p v_colour_c^2 (exact).
"""

import warp as wp

from vista_kernels.splat_backward import alpha_vjp
from vista_kernels.splat_project import SplatCamera, project_vjp
from vista_kernels.splat_raster import RasterData, gaussian_alpha, thread_pixel
from vista_kernels.splat_sh import sh_basis_value, sh_clamp_mask, sh_color_vjp_mean, sh_raw_color, sh_view_direction

Mat83 = wp.types.matrix(shape=(8, 3), dtype=wp.float32)
Mat34 = wp.types.matrix(shape=(3, 4), dtype=wp.float32)


@wp.struct
class FisherJacobians:
    """Per-Gaussian Jacobians: rows (mean2d x, y, conic a, b, c, colour r, g, b) x columns."""

    mean: wp.array(dtype=Mat83)
    quat: wp.array(dtype=Mat34)
    scale: wp.array(dtype=wp.mat33)


# Squared per-pixel gradients of one Gaussian, packed: means 3, quats 4, scales 3, opacity 1,
# colour 3 (the colour entries hold sum_p v_colour^2, expanded to SH by expand_fisher_sh).
FisherGrad = wp.types.vector(length=14, dtype=wp.float32)


@wp.kernel
def compute_fisher_jacobians(
    means: wp.array(dtype=wp.vec3),
    quats: wp.array(dtype=wp.vec4),
    scales: wp.array(dtype=wp.vec3),
    cam: SplatCamera,
    conics: wp.array(dtype=wp.vec3),
    radii: wp.array(dtype=wp.int32),
    sh: wp.array2d(dtype=wp.vec3),
    campos: wp.vec3,
    degree: int,
    jac: FisherJacobians,
):
    """Jacobians of the projection and SH colour of each visible Gaussian.

    Launch dim: N. Inputs: means / quats / scales [N], cam, conics / radii [N] from
    project_gaussians, sh [N, K] vec3 (any [N, >=1] array when degree < 0: plain RGB, whose
    colour does not depend on the mean), campos, degree. Outputs: jac (arrays [N]); culled
    Gaussians are left as allocated (zeros): they are never composited.
    """
    i = wp.tid()
    if radii[i] <= 0:
        return
    mean = means[i]
    q = quats[i]
    s = scales[i]
    conic = conics[i]
    jm = Mat83()
    jq = Mat34()
    js = wp.mat33()
    for r in range(5):
        v2 = wp.vec2(0.0)
        vc = wp.vec3(0.0)
        if r < 2:
            v2[r] = 1.0
        else:
            vc[r - 2] = 1.0
        v_mean, v_quat, v_scale = project_vjp(cam, mean, q, s, conic, v2, vc, 0.0)
        for c in range(3):
            jm[r, c] = v_mean[c]
        if r >= 2:
            for c in range(4):
                jq[r - 2, c] = v_quat[c]
            for c in range(3):
                js[r - 2, c] = v_scale[c]
    if degree > 0:
        d, length = sh_view_direction(mean, campos)
        mask = sh_clamp_mask(sh_raw_color(degree, sh, i, d))
        for ch in range(3):
            e = wp.vec3(0.0)
            e[ch] = mask[ch]
            v_mean = sh_color_vjp_mean(degree, sh, i, d, length, e)
            for c in range(3):
                jm[5 + ch, c] = v_mean[c]
    jac.mean[i] = jm
    jac.quat[i] = jq
    jac.scale[i] = js


@wp.func
def pixel_fisher(
    data: RasterData, jac: FisherJacobians, g: int, px: float, py: float, trans: float, s_rgb: wp.vec3
):
    """Squared parameter gradients of sum_c rgb at one pixel for Gaussian g, back to front.

    Returns (used, packed squares, transmittance before g, updated S_rgb).
    """
    alpha, vis, dx, dy, used = gaussian_alpha(data, g, px, py)
    out = FisherGrad()
    if used:
        ra = 1.0 / (1.0 - alpha)
        trans = trans * ra
        w = alpha * trans
        c = data.colors[g]
        v_alpha = wp.dot(wp.vec3(1.0), c * trans - s_rgb * ra)
        v_mean2d, v_conic, v_o = alpha_vjp(data, g, vis, dx, dy, v_alpha)
        jm = jac.mean[g]
        jq = jac.quat[g]
        js = jac.scale[g]
        for j in range(3):
            g_mean = (
                v_mean2d[0] * jm[0, j] + v_mean2d[1] * jm[1, j]
                + v_conic[0] * jm[2, j] + v_conic[1] * jm[3, j] + v_conic[2] * jm[4, j]
                + w * (jm[5, j] + jm[6, j] + jm[7, j])
            )
            g_scale = v_conic[0] * js[0, j] + v_conic[1] * js[1, j] + v_conic[2] * js[2, j]
            out[j] = g_mean * g_mean
            out[7 + j] = g_scale * g_scale
            out[11 + j] = w * w
        for j in range(4):
            g_quat = v_conic[0] * jq[0, j] + v_conic[1] * jq[1, j] + v_conic[2] * jq[2, j]
            out[3 + j] = g_quat * g_quat
        out[10] = v_o * v_o
        s_rgb = s_rgb + w * c
    return used, out, trans, s_rgb


@wp.kernel
def accumulate_fisher(
    data: RasterData,
    t_final: wp.array2d(dtype=float),
    last: wp.array2d(dtype=wp.int32),
    jac: FisherJacobians,
    sums: wp.array(dtype=FisherGrad),
):
    """Add each pixel's squared parameter gradients of sum_c rgb[p, c].

    Launch dim: tiles * 256 with block_dim = vista_kernels.splat_backward.REDUCE_LANES (any block size
    that divides 256 is correct: the squares of a block's pixels are summed with wp.tile_sum
    before one atomic add, as in rasterize_pixels_backward_reduced). Inputs: data, t_final /
    last [H, W] from rasterize_pixels, jac from compute_fisher_jacobians. Output: sums [N]
    FisherGrad (accumulated, zero-initialised by the caller).
    """
    tile, row, col = thread_pixel(data, wp.tid())
    inside = row < data.height and col < data.width
    px = float(col) + 0.5
    py = float(row) + 0.5
    start = data.ranges[tile, 0]
    stop = start
    trans = float(1.0)
    if inside:
        stop = last[row, col]
        trans = t_final[row, col]
    s_rgb = trans * data.background[0]
    block_stop = wp.tile_max(wp.tile(stop))[0]
    for k in range(block_stop - 1, start - 1, -1):
        g = data.gaussian_ids[k]
        squares = FisherGrad()
        hit = int(0)
        if k < stop:
            used, squares, trans, s_rgb = pixel_fisher(data, jac, g, px, py, trans, s_rgb)
            if used:
                hit = 1
        if wp.tile_max(wp.tile(hit))[0] > 0:  # uniform over the block
            wp.tile_atomic_add(sums, wp.tile_sum(wp.tile(squares, preserve_type=True)), offset=(g,))


@wp.kernel
def expand_fisher_sh(
    means: wp.array(dtype=wp.vec3),
    sh: wp.array2d(dtype=wp.vec3),
    campos: wp.vec3,
    degree: int,
    color_sums: wp.array(dtype=wp.vec3),
    fisher_sh: wp.array2d(dtype=wp.vec3),
):
    """Fisher diagonal of the SH coefficients from the per-channel colour sums.

    Launch dim: N. Inputs: means [N], sh [N, K] vec3, campos, degree, color_sums [N] vec3 from
    accumulate_fisher. Output: fisher_sh [N, K] vec3 (k >= (degree + 1)^2 left at zero).
    """
    i = wp.tid()
    d, length = sh_view_direction(means[i], campos)
    masked = wp.cw_mul(sh_clamp_mask(sh_raw_color(degree, sh, i, d)), color_sums[i])
    for k in range((degree + 1) * (degree + 1)):
        b = sh_basis_value(k, d)
        fisher_sh[i, k] = (b * b) * masked
