"""Spherical-harmonics colour of Gaussians (degree 0..3) and its backward.

Constants and basis order are those of vista/splat/sh.py (Inria 3DGS): colour =
max(sum_k basis_k(d) sh[k] + 0.5, 0) per channel, d = normalize(mean - camera centre). The
clamp passes no gradient where active (raw + 0.5 < 0), as torch.clamp_min does.
"""

import warp as wp

SH_C0 = wp.constant(0.28209479177387814)
SH_C1 = wp.constant(0.4886025119029199)
SH_C2_0 = wp.constant(1.0925484305920792)
SH_C2_1 = wp.constant(-1.0925484305920792)
SH_C2_2 = wp.constant(0.31539156525252005)
SH_C2_3 = wp.constant(-1.0925484305920792)
SH_C2_4 = wp.constant(0.5462742152960396)
SH_C3_0 = wp.constant(-0.5900435899266435)
SH_C3_1 = wp.constant(2.890611442640554)
SH_C3_2 = wp.constant(-0.4570457994644658)
SH_C3_3 = wp.constant(0.3731763325901154)
SH_C3_4 = wp.constant(-0.4570457994644658)
SH_C3_5 = wp.constant(1.445305721320277)
SH_C3_6 = wp.constant(-0.5900435899266435)


@wp.func
def sh_basis_value(k: int, d: wp.vec3) -> float:
    """Basis function k (0..15, Inria order) at the unit direction d."""
    x = d[0]
    y = d[1]
    z = d[2]
    xx = x * x
    yy = y * y
    zz = z * z
    result = SH_C0
    if k == 1:
        result = -SH_C1 * y
    elif k == 2:
        result = SH_C1 * z
    elif k == 3:
        result = -SH_C1 * x
    elif k == 4:
        result = SH_C2_0 * x * y
    elif k == 5:
        result = SH_C2_1 * y * z
    elif k == 6:
        result = SH_C2_2 * (2.0 * zz - xx - yy)
    elif k == 7:
        result = SH_C2_3 * x * z
    elif k == 8:
        result = SH_C2_4 * (xx - yy)
    elif k == 9:
        result = SH_C3_0 * y * (3.0 * xx - yy)
    elif k == 10:
        result = SH_C3_1 * x * y * z
    elif k == 11:
        result = SH_C3_2 * y * (4.0 * zz - xx - yy)
    elif k == 12:
        result = SH_C3_3 * z * (2.0 * zz - 3.0 * xx - 3.0 * yy)
    elif k == 13:
        result = SH_C3_4 * x * (4.0 * zz - xx - yy)
    elif k == 14:
        result = SH_C3_5 * z * (xx - yy)
    elif k == 15:
        result = SH_C3_6 * x * (xx - 3.0 * yy)
    return result


@wp.func
def sh_basis_gradient(k: int, d: wp.vec3) -> wp.vec3:
    """Gradient of basis function k with respect to the (unnormalised treatment of) d = (x, y, z)."""
    x = d[0]
    y = d[1]
    z = d[2]
    xx = x * x
    yy = y * y
    zz = z * z
    g = wp.vec3(0.0)
    if k == 1:
        g = wp.vec3(0.0, -SH_C1, 0.0)
    elif k == 2:
        g = wp.vec3(0.0, 0.0, SH_C1)
    elif k == 3:
        g = wp.vec3(-SH_C1, 0.0, 0.0)
    elif k == 4:
        g = SH_C2_0 * wp.vec3(y, x, 0.0)
    elif k == 5:
        g = SH_C2_1 * wp.vec3(0.0, z, y)
    elif k == 6:
        g = SH_C2_2 * wp.vec3(-2.0 * x, -2.0 * y, 4.0 * z)
    elif k == 7:
        g = SH_C2_3 * wp.vec3(z, 0.0, x)
    elif k == 8:
        g = SH_C2_4 * wp.vec3(2.0 * x, -2.0 * y, 0.0)
    elif k == 9:
        g = SH_C3_0 * wp.vec3(6.0 * x * y, 3.0 * xx - 3.0 * yy, 0.0)
    elif k == 10:
        g = SH_C3_1 * wp.vec3(y * z, x * z, x * y)
    elif k == 11:
        g = SH_C3_2 * wp.vec3(-2.0 * x * y, 4.0 * zz - xx - 3.0 * yy, 8.0 * y * z)
    elif k == 12:
        g = SH_C3_3 * wp.vec3(-6.0 * x * z, -6.0 * y * z, 6.0 * zz - 3.0 * xx - 3.0 * yy)
    elif k == 13:
        g = SH_C3_4 * wp.vec3(4.0 * zz - 3.0 * xx - yy, -2.0 * x * y, 8.0 * x * z)
    elif k == 14:
        g = SH_C3_5 * wp.vec3(2.0 * x * z, -2.0 * y * z, xx - yy)
    elif k == 15:
        g = SH_C3_6 * wp.vec3(3.0 * xx - 3.0 * yy, -6.0 * x * y, 0.0)
    return g


@wp.func
def sh_view_direction(mean: wp.vec3, campos: wp.vec3):
    """Unit direction camera centre -> mean, and the length of the unnormalised vector."""
    d = mean - campos
    length = wp.max(wp.length(d), 1.0e-12)
    return d / length, length


@wp.func
def sh_raw_color(degree: int, sh: wp.array2d(dtype=wp.vec3), i: int, d: wp.vec3) -> wp.vec3:
    """sum_k basis_k(d) sh[i, k] + 0.5 before the clamp."""
    n = (degree + 1) * (degree + 1)
    c = wp.vec3(0.5)
    for k in range(n):
        c += sh_basis_value(k, d) * sh[i, k]
    return c


@wp.func
def sh_clamp_mask(raw: wp.vec3) -> wp.vec3:
    """1 where the clamp at zero is inactive (gradient passes), else 0."""
    return wp.vec3(
        wp.where(raw[0] >= 0.0, 1.0, 0.0), wp.where(raw[1] >= 0.0, 1.0, 0.0), wp.where(raw[2] >= 0.0, 1.0, 0.0)
    )


@wp.func
def sh_color_vjp_mean(
    degree: int, sh: wp.array2d(dtype=wp.vec3), i: int, d: wp.vec3, length: float, v_raw: wp.vec3
) -> wp.vec3:
    """Gradient w.r.t. the mean of dot(v_raw, raw colour) through the view direction."""
    n = (degree + 1) * (degree + 1)
    v_dir = wp.vec3(0.0)
    for k in range(1, n):
        v_dir += wp.dot(sh[i, k], v_raw) * sh_basis_gradient(k, d)
    return (v_dir - d * wp.dot(d, v_dir)) / length


@wp.kernel
def evaluate_sh_colors(
    means: wp.array(dtype=wp.vec3),
    sh: wp.array2d(dtype=wp.vec3),
    campos: wp.vec3,
    degree: int,
    colors: wp.array(dtype=wp.vec3),
):
    """Colour of each Gaussian seen from campos.

    Launch dim: N. Inputs: means [N] vec3, sh [N, K] vec3 (K >= (degree + 1)^2), campos, degree.
    Output: colors [N] vec3.
    """
    i = wp.tid()
    d, length = sh_view_direction(means[i], campos)
    raw = sh_raw_color(degree, sh, i, d)
    colors[i] = wp.vec3(wp.max(raw[0], 0.0), wp.max(raw[1], 0.0), wp.max(raw[2], 0.0))


@wp.kernel
def evaluate_sh_colors_backward(
    means: wp.array(dtype=wp.vec3),
    sh: wp.array2d(dtype=wp.vec3),
    campos: wp.vec3,
    degree: int,
    v_colors: wp.array(dtype=wp.vec3),
    v_sh: wp.array2d(dtype=wp.vec3),
    v_means: wp.array(dtype=wp.vec3),
):
    """Backward of evaluate_sh_colors.

    Launch dim: N. Inputs: as the forward plus v_colors [N] vec3. Outputs: v_sh [N, K] vec3
    (written for k < (degree + 1)^2; the rest left as allocated, zeros), v_means [N] vec3
    (added to: one thread per Gaussian, no atomics needed).
    """
    i = wp.tid()
    d, length = sh_view_direction(means[i], campos)
    raw = sh_raw_color(degree, sh, i, d)
    v_raw = wp.cw_mul(v_colors[i], sh_clamp_mask(raw))
    n = (degree + 1) * (degree + 1)
    for k in range(n):
        v_sh[i, k] = sh_basis_value(k, d) * v_raw
    if degree > 0:
        v_means[i] = v_means[i] + sh_color_vjp_mean(degree, sh, i, d, length, v_raw)
