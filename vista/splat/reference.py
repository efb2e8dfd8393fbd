"""Dense pure-torch twin of the Warp Gaussian splatting rasterizer.

`rasterize_reference` evaluates every pixel against every Gaussian (memory H*W*N), so it is for
small images and tests only; it is differentiable by autograd and follows exactly the rules of
the kernels in vista_kernels/splat_*.py, which are tested against it. `fisher_diagonal_reference`
is the FisherRF diagonal by autograd over pixels. Input validation is shared with the Warp
renderer (vista/splat/inputs.py); the renderer does not use this module.

The rules (identical in the kernels; constants as in gsplat and Inria's 3DGS rasterizer):

Projection (per Gaussian)
- quats are (w, x, y, z), normalised inside; Sigma = R diag(s)^2 R^T.
- viewmat = the camera's world-to-camera (the rigid inverse of its c2w, vista.splat.inputs).
  Camera point t = viewmat[:3, :3] @ mean + viewmat[:3, 3] (OpenCV: x right, y down, z forward).
  Culled when t.z < near or t.z > far.
- mean2d = (fx t.x / t.z + cx, fy t.y / t.z + cy).
- EWA: cov2d = J W Sigma W^T J^T + 0.3 I with J = [[fx/z, 0, -fx u/z], [0, fy/z, -fy v/z]],
  z = t.z, u = clamp(t.x / z, -1.3 tan_x, 1.3 tan_x), tan_x = 0.5 width / fx (v likewise):
  the Jacobian is evaluated at the view-frustum margin for Gaussians far outside the image
  (Inria's 1.3 x tan(fov / 2) limit), which keeps huge off-screen splats bounded. The clamp
  passes no gradient where active. mean2d itself is not clamped.
- Culled when det(cov2d) <= 0. conic = inverse of cov2d as (a, b, c) for [[a, b], [b, c]].
- radius = ceil(3 sqrt(lambda_max)), lambda_max = m + sqrt(max(0.01, m^2 - det)),
  m = (cov2d_00 + cov2d_11) / 2 (gsplat). Culled when radius <= 0 or the box
  [mean2d - radius, mean2d + radius] lies completely outside the image.
- Tiles are 16 x 16 pixels. A Gaussian touches tiles tx in [floor((mx - r) / 16),
  ceil((mx + r) / 16)) and ty likewise, clamped to the tile grid; it is evaluated only at the
  pixels of the tiles it touches (so a pixel outside the 3-sigma box but inside a touched tile
  still sees it: that is what the tiled kernels do, and the twin reproduces it exactly).

Colour
- colors [N, 3]: used as given. SH [N, K, 3]: vista.splat.sh.sh_to_color with the view direction
  normalize(mean - camera centre), camera centre = -R^T t (Inria: +0.5, clamp at 0).

Compositing (per pixel, Gaussians in increasing depth t.z; ties keep the input order)
- pixel (i, j) is sampled at (j + 0.5, i + 0.5); d = mean2d - pixel;
  sigma = 0.5 (a dx^2 + c dy^2) + b dx dy; skipped when sigma < 0.
- alpha = min(0.99, o exp(-sigma)); skipped when alpha < 1/255.
- Termination (gsplat's rule): with T the transmittance before this Gaussian, if
  T (1 - alpha) <= 1e-4 the pixel stops BEFORE adding this Gaussian; nothing after it is added.
- w_i = alpha_i T_i. rgb = sum w_i c_i + T_final background; depth = sum w_i z_i (not
  normalised: divide by alpha for the expected depth of the visible part); alpha = 1 - T_final;
  features = sum w_i f_i (no background).
"""

from __future__ import annotations

import torch

from vista.geometry import quat_to_rotmat
from vista.splat.inputs import RenderOutput, SplatInputs, prepare_inputs
from vista.splat.sh import sh_to_color

TILE_SIZE = 16
ALPHA_MIN = 1.0 / 255.0
ALPHA_MAX = 0.99
TRANSMITTANCE_MIN = 1e-4
COV2D_BLUR = 0.3
FRUSTUM_MARGIN = 1.3
RADIUS_SIGMAS = 3.0
EIGEN_FLOOR = 0.01


def project_reference(inputs: SplatInputs):
    """EWA projection of every Gaussian (rules in the module docstring).

    Returns:
        means2d [N, 2], conics [N, 3] (a, b, c), depths [N] (camera z), radii [N] int32,
        valid [N] bool. Culled rows of means2d / conics are finite but meaningless.
    """
    means, viewmat, K = inputs.means, inputs.viewmat, inputs.K
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    rot_w, trans_w = viewmat[:3, :3], viewmat[:3, 3]
    t = means @ rot_w.T + trans_w
    z = t[:, 2]
    in_depth = (z >= inputs.near) & (z <= inputs.far)
    z_safe = torch.where(in_depth, z, torch.ones_like(z))  # keeps culled rows finite for autograd
    u = t[:, 0] / z_safe
    v = t[:, 1] / z_safe
    means2d = torch.stack([fx * u + cx, fy * v + cy], dim=-1)

    lim_x = FRUSTUM_MARGIN * 0.5 * inputs.width / fx
    lim_y = FRUSTUM_MARGIN * 0.5 * inputs.height / fy
    uc = torch.clamp(u, -lim_x, lim_x)
    vc = torch.clamp(v, -lim_y, lim_y)
    zero = torch.zeros_like(z)
    jac = torch.stack(
        [fx / z_safe, zero, -fx * uc / z_safe, zero, fy / z_safe, -fy * vc / z_safe], dim=-1
    ).reshape(-1, 2, 3)
    rot = quat_to_rotmat(inputs.quats)
    m = rot * inputs.scales[:, None, :]
    cov3d = m @ m.transpose(1, 2)
    jw = jac @ rot_w
    cov2d = jw @ cov3d @ jw.transpose(1, 2)
    a = cov2d[:, 0, 0] + COV2D_BLUR
    b = cov2d[:, 0, 1]
    c = cov2d[:, 1, 1] + COV2D_BLUR
    det = a * c - b * b
    ok_det = det > 0
    det_safe = torch.where(ok_det, det, torch.ones_like(det))
    conics = torch.stack([c / det_safe, -b / det_safe, a / det_safe], dim=-1)
    with torch.no_grad():
        mid = 0.5 * (a + c)
        lam = mid + torch.sqrt(torch.clamp_min(mid * mid - det, EIGEN_FLOOR))
        radius = torch.ceil(RADIUS_SIGMAS * torch.sqrt(torch.clamp_min(lam, 0.0)))
        mx, my = means2d[:, 0], means2d[:, 1]
        on_screen = (
            (mx + radius > 0) & (mx - radius < inputs.width) & (my + radius > 0) & (my - radius < inputs.height)
        )
        valid = in_depth & ok_det & (radius > 0) & on_screen
        radii = torch.where(valid, radius, torch.zeros_like(radius)).to(torch.int32)
    return means2d, conics, z, radii, valid


def view_colors_reference(inputs: SplatInputs) -> torch.Tensor:
    """Per-Gaussian colour [N, 3]: the RGB given, or SH evaluated along the view direction."""
    if inputs.sh_degree is None:
        return inputs.colors
    rot_w, trans_w = inputs.viewmat[:3, :3], inputs.viewmat[:3, 3]
    campos = -(rot_w.T @ trans_w)
    dirs = inputs.means - campos
    dirs = dirs / dirs.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    return sh_to_color(inputs.sh_degree, inputs.colors, dirs)


def _tile_mask(means2d, radii, valid, width, height):
    """[P, N] bool: Gaussian n is evaluated at pixel p (its tile box contains p's tile)."""
    tiles_x = (width + TILE_SIZE - 1) // TILE_SIZE
    tiles_y = (height + TILE_SIZE - 1) // TILE_SIZE
    r = radii.to(means2d.dtype)
    mx, my = means2d[:, 0], means2d[:, 1]
    x0 = torch.clamp(torch.floor((mx - r) / TILE_SIZE), 0, tiles_x)
    x1 = torch.clamp(torch.ceil((mx + r) / TILE_SIZE), 0, tiles_x)
    y0 = torch.clamp(torch.floor((my - r) / TILE_SIZE), 0, tiles_y)
    y1 = torch.clamp(torch.ceil((my + r) / TILE_SIZE), 0, tiles_y)
    rows = torch.arange(height, device=means2d.device)
    cols = torch.arange(width, device=means2d.device)
    ty = (rows // TILE_SIZE).to(means2d.dtype)[:, None].expand(height, width).reshape(-1, 1)
    tx = (cols // TILE_SIZE).to(means2d.dtype)[None, :].expand(height, width).reshape(-1, 1)
    return valid[None, :] & (tx >= x0) & (tx < x1) & (ty >= y0) & (ty < y1)


def rasterize_reference(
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
) -> RenderOutput:
    """Render one camera densely in torch (every pixel x every Gaussian). Small sizes only.

    Args:
        means: [N, 3] world positions (metres).
        quats: [N, 4] rotations (w, x, y, z), any non-zero norm.
        scales: [N, 3] standard deviations along the local axes (metres, positive).
        opacities: [N] in [0, 1].
        colors: [N, 3] RGB, or SH coefficients [N, K, 3] (see sh_degree).
        cameras: one camera, a vista.cameras.Cameras of length 1 (K, rigid OpenCV c2w, size).
        sh_degree: SH degree 0..3 used when colors is [N, K, 3] (default: from K).
        features: [N, F] optional per-Gaussian features, composited like colour.
        background: [3] colour behind the Gaussians (default black).
        near, far: clip distances along the camera z axis.
        device: torch/Warp device (default: that of `means`).
    Returns:
        RenderOutput (rgb [H, W, 3], depth [H, W], alpha [H, W], features [H, W, F] or None,
        means2d [N, 2], radii [N]). Differentiable w.r.t. every floating input.
    """
    inp = prepare_inputs(
        means, quats, scales, opacities, colors, cameras, sh_degree=sh_degree,
        features=features, background=background, near=near, far=far, device=device,
    )
    return _render_dense(inp)


def _render_dense(inp: SplatInputs) -> RenderOutput:
    h, w = inp.height, inp.width
    means2d, conics, depths, radii, valid = project_reference(inp)
    # The masked tensor is the one composited, so means2d.retain_grad() sees the real gradient.
    means2d = torch.where(valid[:, None], means2d, torch.zeros_like(means2d))
    colors = view_colors_reference(inp)
    n = inp.means.shape[0]
    dev = inp.means.device
    n_feat = None if inp.features is None else inp.features.shape[1]
    if n == 0:
        rgb = inp.background.expand(h, w, 3).clone()
        feats = None if n_feat is None else torch.zeros(h, w, n_feat, device=dev)
        zeros = torch.zeros(h, w, device=dev)
        return RenderOutput(rgb, zeros, zeros.clone(), feats, means2d, radii)

    # Culled depths sort anywhere: their alpha is forced to zero below.
    order = torch.argsort(depths.detach(), stable=True)
    rows = torch.arange(h, device=dev, dtype=torch.float32) + 0.5
    cols = torch.arange(w, device=dev, dtype=torch.float32) + 0.5
    px = cols[None, :].expand(h, w).reshape(-1, 1)
    py = rows[:, None].expand(h, w).reshape(-1, 1)
    m2 = means2d[order]
    cn = conics[order]
    dx = m2[None, :, 0] - px
    dy = m2[None, :, 1] - py
    sigma = 0.5 * (cn[None, :, 0] * dx * dx + cn[None, :, 2] * dy * dy) + cn[None, :, 1] * dx * dy
    alpha = torch.clamp_max(inp.opacities[order][None, :] * torch.exp(-sigma), ALPHA_MAX)
    mask = _tile_mask(m2.detach(), radii[order], valid[order], w, h)
    mask = mask & (sigma.detach() >= 0) & (alpha.detach() >= ALPHA_MIN)
    alpha = torch.where(mask, alpha, torch.zeros_like(alpha))
    with torch.no_grad():
        trans_after = torch.cumprod(1.0 - alpha, dim=1)
        keep = torch.cumsum((trans_after <= TRANSMITTANCE_MIN).to(torch.int32), dim=1) == 0
    alpha = torch.where(keep, alpha, torch.zeros_like(alpha))
    trans_incl = torch.cumprod(1.0 - alpha, dim=1)
    trans_before = torch.cat([torch.ones_like(trans_incl[:, :1]), trans_incl[:, :-1]], dim=1)
    weights = alpha * trans_before  # [P, N]
    t_final = trans_incl[:, -1]
    rgb = weights @ colors[order] + t_final[:, None] * inp.background[None, :]
    depth = weights @ depths[order]
    feats = None
    if inp.features is not None:
        feats = (weights @ inp.features[order]).reshape(h, w, n_feat)
    return RenderOutput(
        rgb.reshape(h, w, 3), depth.reshape(h, w), (1.0 - t_final).reshape(h, w), feats, means2d, radii
    )


def fisher_diagonal_reference(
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
) -> dict[str, torch.Tensor]:
    """FisherRF diagonal by autograd: H_j = sum_p (d sum_c rgb[p, c] / d theta_j)^2. Tiny images only.

    One backward pass per pixel (batched through torch's vmap when it can, else a loop). `wrt`
    as in vista.splat.renderer.fisher_diagonal: "inputs" (scales, opacities) or "training"
    (log-scales, opacity logits); here the training case differentiates the logits directly,
    so it checks the renderer's chain-rule factors independently.

    Returns:
        dict means [N, 3], quats [N, 4], scales [N, 3], opacities [N], and colors [N, 3] (RGB
        input) or sh [N, K, 3] (SH input).
    """
    if wrt not in ("inputs", "training"):
        raise ValueError(f"wrt: expected 'inputs' or 'training', got {wrt!r}")
    inp = prepare_inputs(
        means, quats, scales, opacities, colors, cameras, sh_degree=sh_degree,
        features=None, background=background, near=near, far=far, device=device,
    )
    leaves = {
        "means": inp.means.detach().clone().requires_grad_(True),
        "quats": inp.quats.detach().clone().requires_grad_(True),
        "scales": inp.scales.detach().clone(),
        "opacities": inp.opacities.detach().clone(),
        "colors": inp.colors.detach().clone().requires_grad_(True),
    }
    if wrt == "training":
        leaves["scales"] = torch.log(leaves["scales"]).requires_grad_(True)
        leaves["opacities"] = torch.logit(leaves["opacities"].clamp(1e-7, 1 - 1e-7)).requires_grad_(True)
    else:
        leaves["scales"].requires_grad_(True)
        leaves["opacities"].requires_grad_(True)
    inp.means, inp.quats, inp.colors = leaves["means"], leaves["quats"], leaves["colors"]
    if wrt == "training":
        inp.scales = torch.exp(leaves["scales"])
        inp.opacities = torch.sigmoid(leaves["opacities"])
    else:
        inp.scales, inp.opacities = leaves["scales"], leaves["opacities"]
    inp.background = inp.background.detach()
    key_colors = "colors" if inp.sh_degree is None else "sh"
    names = ["means", "quats", "scales", "opacities", "colors"]
    n_pix = inp.height * inp.width
    if inp.means.shape[0] == 0:
        out = {k: torch.zeros_like(leaves[k]) for k in names}
        out[key_colors] = out.pop("colors")
        return out
    per_pixel = _render_dense(inp).rgb.sum(dim=-1).reshape(-1)
    params = [leaves[k] for k in names]
    try:
        eye = torch.eye(n_pix, device=per_pixel.device)
        grads = torch.autograd.grad(per_pixel, params, grad_outputs=eye, is_grads_batched=True, allow_unused=True)
        sums = [torch.zeros_like(p) if g is None else (g * g).sum(dim=0) for p, g in zip(params, grads)]
    except RuntimeError:
        sums = [torch.zeros_like(p) for p in params]
        for pixel in range(n_pix):
            grads = torch.autograd.grad(per_pixel[pixel], params, retain_graph=True, allow_unused=True)
            for total, g in zip(sums, grads):
                if g is not None:
                    total += g * g
    out = {k: s.detach() for k, s in zip(names, sums)}
    out[key_colors] = out.pop("colors")
    return out
