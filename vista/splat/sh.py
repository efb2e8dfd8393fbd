"""Real spherical harmonics up to degree 3 (Inria 3DGS convention), in torch.

The Warp kernels (vista_kernels/splat_sh.py) use the same constants and basis order; this module is
the reference they are tested against and the helper the trainer uses to convert colours.

Convention (Inria 3DGS / gsplat): colour = sum_k basis_k(d) * sh[k] + 0.5, clamped at 0 from
below (no upper clamp), where d is the unit view direction from the camera centre to the
Gaussian's mean in world coordinates. The clamp passes no gradient where it is active.
Coefficients are stored [N, K, 3] with K >= (degree + 1)^2; extra coefficients are ignored.
"""

from __future__ import annotations

import torch

SH_C0 = 0.28209479177387814
SH_C1 = 0.4886025119029199
SH_C2 = (
    1.0925484305920792,
    -1.0925484305920792,
    0.31539156525252005,
    -1.0925484305920792,
    0.5462742152960396,
)
SH_C3 = (
    -0.5900435899266435,
    2.890611442640554,
    -0.4570457994644658,
    0.3731763325901154,
    -0.4570457994644658,
    1.445305721320277,
    -0.5900435899266435,
)

MAX_SH_DEGREE = 3


def num_sh_bases(degree: int) -> int:
    """Number of coefficients K = (degree + 1)^2 of an SH expansion of `degree` (0..3)."""
    if degree not in (0, 1, 2, 3):
        raise ValueError(f"sh_degree: expected 0, 1, 2 or 3, got {degree!r}")
    return (degree + 1) ** 2


def sh_basis(degree: int, dirs: torch.Tensor) -> torch.Tensor:
    """SH basis values for unit directions.

    Args:
        degree: 0..3.
        dirs: [N, 3] unit directions (x, y, z).
    Returns:
        [N, (degree + 1)^2] basis values in the Inria order.
    """
    x, y, z = dirs[:, 0], dirs[:, 1], dirs[:, 2]
    out = [torch.full_like(x, SH_C0)]
    if degree > 0:
        out += [-SH_C1 * y, SH_C1 * z, -SH_C1 * x]
    if degree > 1:
        xx, yy, zz = x * x, y * y, z * z
        out += [
            SH_C2[0] * x * y,
            SH_C2[1] * y * z,
            SH_C2[2] * (2.0 * zz - xx - yy),
            SH_C2[3] * x * z,
            SH_C2[4] * (xx - yy),
        ]
    if degree > 2:
        out += [
            SH_C3[0] * y * (3.0 * xx - yy),
            SH_C3[1] * x * y * z,
            SH_C3[2] * y * (4.0 * zz - xx - yy),
            SH_C3[3] * z * (2.0 * zz - 3.0 * xx - 3.0 * yy),
            SH_C3[4] * x * (4.0 * zz - xx - yy),
            SH_C3[5] * z * (xx - yy),
            SH_C3[6] * x * (xx - 3.0 * yy),
        ]
    return torch.stack(out, dim=-1)


def sh_to_color(degree: int, coeffs: torch.Tensor, dirs: torch.Tensor) -> torch.Tensor:
    """View-dependent colour: clamp_min(sum_k basis_k(dirs) * coeffs[:, k] + 0.5, 0).

    Args:
        degree: 0..3.
        coeffs: [N, K, 3] with K >= (degree + 1)^2.
        dirs: [N, 3] unit view directions (camera centre -> mean).
    Returns:
        [N, 3] colours.
    """
    k = num_sh_bases(degree)
    basis = sh_basis(degree, dirs)  # [N, k]
    raw = (basis[:, :, None] * coeffs[:, :k, :]).sum(dim=1)
    return torch.clamp_min(raw + 0.5, 0.0)


def rgb_to_sh(rgb: torch.Tensor) -> torch.Tensor:
    """DC coefficient [..., 3] whose degree-0 colour equals `rgb` (inverse of the +0.5 offset)."""
    return (rgb - 0.5) / SH_C0


def sh_to_rgb(dc: torch.Tensor, *, clamp: bool) -> torch.Tensor:
    """Degree-0 colour C0 dc + 0.5 of DC coefficients [..., 3].

    clamp: True clamps to [0, 1] (a model's view-independent colour, GaussianModel.colors);
    False leaves it as is (the exact inverse of `rgb_to_sh`). No default: every call site says
    which one it means.
    """
    rgb = dc * SH_C0 + 0.5
    return torch.clamp(rgb, 0.0, 1.0) if clamp else rgb
