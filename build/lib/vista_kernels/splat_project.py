"""EWA projection of 3D Gaussians to the image (forward and hand-written backward).

Rules (documented in full, and mirrored in torch, in vista/splat/reference.py): quaternion
(w, x, y, z) normalised inside, Sigma = R diag(s)^2 R^T, camera point t = W mean + w, culled
outside [near, far] in t.z, mean2d = (fx t.x / t.z + cx, fy t.y / t.z + cy), cov2d =
J W Sigma W^T J^T + 0.3 I with the Jacobian evaluated at x/z, y/z clamped to 1.3 tan(fov / 2),
conic = cov2d^-1 stored (a, b, c), radius = ceil(3 sqrt(lambda_max)) with gsplat's 0.01 floor on
the discriminant, culled when det <= 0, radius <= 0 or the 3-sigma box misses the image.
"""

import warp as wp

TILE_SIZE = wp.constant(16)
COV2D_BLUR = wp.constant(0.3)
FRUSTUM_MARGIN = wp.constant(1.3)
EIGEN_FLOOR = wp.constant(0.01)


@wp.struct
class SplatCamera:
    """World-to-camera transform (OpenCV), intrinsics, image and tile grid, clip planes."""

    viewmat: wp.mat44
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    tiles_x: int
    tiles_y: int
    near: float
    far: float


@wp.func
def quat_to_rotation(q: wp.vec4) -> wp.mat33:
    """Rotation of the unit quaternion q = (w, x, y, z) (already normalised)."""
    w = q[0]
    x = q[1]
    y = q[2]
    z = q[3]
    return wp.mat33(
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
        2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
        2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y),
    )


@wp.func
def view_rotation(cam: SplatCamera) -> wp.mat33:
    m = cam.viewmat
    return wp.mat33(m[0, 0], m[0, 1], m[0, 2], m[1, 0], m[1, 1], m[1, 2], m[2, 0], m[2, 1], m[2, 2])


@wp.func
def camera_point(cam: SplatCamera, mean: wp.vec3) -> wp.vec3:
    m = cam.viewmat
    return view_rotation(cam) * mean + wp.vec3(m[0, 3], m[1, 3], m[2, 3])


@wp.func
def projection_jacobian(cam: SplatCamera, t: wp.vec3) -> wp.mat33:
    """EWA Jacobian as a 3x3 whose last row is zero (only the 2x3 block is used)."""
    rz = 1.0 / t[2]
    lim_x = FRUSTUM_MARGIN * 0.5 * float(cam.width) / cam.fx
    lim_y = FRUSTUM_MARGIN * 0.5 * float(cam.height) / cam.fy
    uc = wp.clamp(t[0] * rz, -lim_x, lim_x)
    vc = wp.clamp(t[1] * rz, -lim_y, lim_y)
    return wp.mat33(cam.fx * rz, 0.0, -cam.fx * uc * rz, 0.0, cam.fy * rz, -cam.fy * vc * rz, 0.0, 0.0, 0.0)


@wp.func
def covariance_2d(cam: SplatCamera, t: wp.vec3, q: wp.vec4, s: wp.vec3) -> wp.vec3:
    """(a, b, c) of the blurred 2D covariance [[a, b], [b, c]]."""
    r = quat_to_rotation(wp.normalize(q))
    m = r * wp.diag(s)
    jw = projection_jacobian(cam, t) * view_rotation(cam)
    t2 = jw * m
    cov = t2 * wp.transpose(t2)
    return wp.vec3(cov[0, 0] + COV2D_BLUR, cov[0, 1], cov[1, 1] + COV2D_BLUR)


@wp.func
def tile_rect(cam: SplatCamera, mx: float, my: float, radius: float):
    """Tiles [x0, x1) x [y0, y1) touched by the box mean2d +- radius, clamped to the grid."""
    ts = float(TILE_SIZE)
    x0 = wp.clamp(int(wp.floor((mx - radius) / ts)), 0, cam.tiles_x)
    x1 = wp.clamp(int(wp.ceil((mx + radius) / ts)), 0, cam.tiles_x)
    y0 = wp.clamp(int(wp.floor((my - radius) / ts)), 0, cam.tiles_y)
    y1 = wp.clamp(int(wp.ceil((my + radius) / ts)), 0, cam.tiles_y)
    return x0, x1, y0, y1


@wp.kernel
def project_gaussians(
    means: wp.array(dtype=wp.vec3),
    quats: wp.array(dtype=wp.vec4),
    scales: wp.array(dtype=wp.vec3),
    cam: SplatCamera,
    means2d: wp.array(dtype=wp.vec2),
    conics: wp.array(dtype=wp.vec3),
    depths: wp.array(dtype=float),
    radii: wp.array(dtype=wp.int32),
    tile_counts: wp.array(dtype=wp.int32),
):
    """Project each Gaussian; culled ones get radius 0, zero mean2d / conic and no tiles.

    Launch dim: N. Inputs: means [N] vec3, quats [N] vec4 (w, x, y, z), scales [N] vec3, cam.
    Outputs: means2d [N] vec2 (pixels), conics [N] vec3, depths [N] (camera z, written for all),
    radii [N] int32, tile_counts [N] int32 (tiles touched by the 3-sigma box).
    """
    i = wp.tid()
    t = camera_point(cam, means[i])
    depths[i] = t[2]
    means2d[i] = wp.vec2(0.0)
    conics[i] = wp.vec3(0.0)
    radii[i] = 0
    tile_counts[i] = 0
    if t[2] < cam.near or t[2] > cam.far:
        return
    cov = covariance_2d(cam, t, quats[i], scales[i])
    det = cov[0] * cov[2] - cov[1] * cov[1]
    if det <= 0.0:
        return
    mid = 0.5 * (cov[0] + cov[2])
    lam = mid + wp.sqrt(wp.max(mid * mid - det, EIGEN_FLOOR))
    radius = wp.ceil(3.0 * wp.sqrt(wp.max(lam, 0.0)))
    mx = cam.fx * (t[0] / t[2]) + cam.cx
    my = cam.fy * (t[1] / t[2]) + cam.cy
    if radius <= 0.0:
        return
    off_x = mx + radius <= 0.0 or mx - radius >= float(cam.width)
    if off_x or my + radius <= 0.0 or my - radius >= float(cam.height):
        return
    x0, x1, y0, y1 = tile_rect(cam, mx, my, radius)
    means2d[i] = wp.vec2(mx, my)
    conics[i] = wp.vec3(cov[2] / det, -cov[1] / det, cov[0] / det)
    radii[i] = int(radius)
    tile_counts[i] = (x1 - x0) * (y1 - y0)


@wp.func
def quat_rotation_vjp(q: wp.vec4, g: wp.mat33) -> wp.vec4:
    """Gradient w.r.t. the unit quaternion q of sum(g * R(q))."""
    w = q[0]
    x = q[1]
    y = q[2]
    z = q[3]
    dw = 2.0 * (-z * g[0, 1] + y * g[0, 2] + z * g[1, 0] - x * g[1, 2] - y * g[2, 0] + x * g[2, 1])
    dx = 2.0 * (
        y * g[0, 1] + z * g[0, 2] + y * g[1, 0] - 2.0 * x * g[1, 1] - w * g[1, 2] + z * g[2, 0] + w * g[2, 1]
        - 2.0 * x * g[2, 2]
    )
    dy = 2.0 * (
        -2.0 * y * g[0, 0] + x * g[0, 1] + w * g[0, 2] + x * g[1, 0] + z * g[1, 2] - w * g[2, 0] + z * g[2, 1]
        - 2.0 * y * g[2, 2]
    )
    dz = 2.0 * (
        -2.0 * z * g[0, 0] - w * g[0, 1] + x * g[0, 2] + w * g[1, 0] - 2.0 * z * g[1, 1] + y * g[1, 2]
        + x * g[2, 0] + y * g[2, 1]
    )
    return wp.vec4(dw, dx, dy, dz)


@wp.func
def project_vjp(
    cam: SplatCamera,
    mean: wp.vec3,
    q_raw: wp.vec4,
    s: wp.vec3,
    conic: wp.vec3,
    v_mean2d: wp.vec2,
    v_conic: wp.vec3,
    v_depth: float,
):
    """Gradients (v_mean, v_quat, v_scale) of a visible Gaussian's projection.

    Linear in the cotangents (v_mean2d, v_conic, v_depth), so the Fisher pass calls it with unit
    cotangents to obtain Jacobian rows.
    """
    rw = view_rotation(cam)
    t = camera_point(cam, mean)
    rz = 1.0 / t[2]
    rz2 = rz * rz
    # conic = cov^-1: dL/dcov = -Q G Q with G the symmetric matrix of v_conic (off-diagonal halved)
    qm = wp.mat22(conic[0], conic[1], conic[1], conic[2])
    gm = wp.mat22(v_conic[0], 0.5 * v_conic[1], 0.5 * v_conic[1], v_conic[2])
    vcov2 = -(qm * gm * qm)
    vcov = wp.mat33(vcov2[0, 0], vcov2[0, 1], 0.0, vcov2[1, 0], vcov2[1, 1], 0.0, 0.0, 0.0, 0.0)

    qn_len = wp.length(q_raw)
    qn = q_raw / qn_len
    r = quat_to_rotation(qn)
    m = r * wp.diag(s)
    sigma = m * wp.transpose(m)
    jac = projection_jacobian(cam, t)
    sigma_c = rw * sigma * wp.transpose(rw)
    v_jac = 2.0 * (vcov * jac * sigma_c)
    v_sigma = wp.transpose(rw) * (wp.transpose(jac) * vcov * jac) * rw
    v_m = 2.0 * (v_sigma * m)
    v_r = v_m * wp.diag(s)
    v_scale = wp.vec3(
        v_m[0, 0] * r[0, 0] + v_m[1, 0] * r[1, 0] + v_m[2, 0] * r[2, 0],
        v_m[0, 1] * r[0, 1] + v_m[1, 1] * r[1, 1] + v_m[2, 1] * r[2, 1],
        v_m[0, 2] * r[0, 2] + v_m[1, 2] * r[1, 2] + v_m[2, 2] * r[2, 2],
    )
    v_qn = quat_rotation_vjp(qn, v_r)
    v_quat = (v_qn - qn * wp.dot(qn, v_qn)) / qn_len

    # Jacobian entries J00 = fx/z, J02 = -fx uc/z, J11 = fy/z, J12 = -fy vc/z; clamp masks the u path.
    lim_x = FRUSTUM_MARGIN * 0.5 * float(cam.width) / cam.fx
    lim_y = FRUSTUM_MARGIN * 0.5 * float(cam.height) / cam.fy
    u = t[0] * rz
    v = t[1] * rz
    uc = wp.clamp(u, -lim_x, lim_x)
    vc = wp.clamp(v, -lim_y, lim_y)
    mask_u = wp.where(u >= -lim_x and u <= lim_x, 1.0, 0.0)
    mask_v = wp.where(v >= -lim_y and v <= lim_y, 1.0, 0.0)
    v_tx = v_mean2d[0] * cam.fx * rz - v_jac[0, 2] * cam.fx * rz2 * mask_u
    v_ty = v_mean2d[1] * cam.fy * rz - v_jac[1, 2] * cam.fy * rz2 * mask_v
    v_tz = (
        v_depth
        - v_mean2d[0] * cam.fx * t[0] * rz2
        - v_mean2d[1] * cam.fy * t[1] * rz2
        - v_jac[0, 0] * cam.fx * rz2
        - v_jac[1, 1] * cam.fy * rz2
        + v_jac[0, 2] * cam.fx * (uc * rz2 + mask_u * t[0] * rz2 * rz)
        + v_jac[1, 2] * cam.fy * (vc * rz2 + mask_v * t[1] * rz2 * rz)
    )
    v_mean = wp.transpose(rw) * wp.vec3(v_tx, v_ty, v_tz)
    return v_mean, v_quat, v_scale


@wp.kernel
def project_gaussians_backward(
    means: wp.array(dtype=wp.vec3),
    quats: wp.array(dtype=wp.vec4),
    scales: wp.array(dtype=wp.vec3),
    cam: SplatCamera,
    conics: wp.array(dtype=wp.vec3),
    radii: wp.array(dtype=wp.int32),
    v_means2d: wp.array(dtype=wp.vec2),
    v_conics: wp.array(dtype=wp.vec3),
    v_depths: wp.array(dtype=float),
    v_means: wp.array(dtype=wp.vec3),
    v_quats: wp.array(dtype=wp.vec4),
    v_scales: wp.array(dtype=wp.vec3),
):
    """Chain screen-space gradients to the 3D parameters.

    Launch dim: N. Inputs: the forward's inputs and outputs (conics, radii) and the cotangents
    v_means2d [N] vec2, v_conics [N] vec3, v_depths [N]. Outputs: v_means [N] vec3 (added to),
    v_quats [N] vec4, v_scales [N] vec3. Culled Gaussians (radius 0) are skipped: they were
    never composited, so all their gradients are zero.
    """
    i = wp.tid()
    if radii[i] <= 0:
        return
    v_mean, v_quat, v_scale = project_vjp(
        cam, means[i], quats[i], scales[i], conics[i], v_means2d[i], v_conics[i], v_depths[i]
    )
    v_means[i] = v_means[i] + v_mean
    v_quats[i] = v_quat
    v_scales[i] = v_scale
