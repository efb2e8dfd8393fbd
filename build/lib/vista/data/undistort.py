"""Lens undistortion of posed images (the OPENCV camera model of nerfstudio / COLMAP).

Model, on normalised camera coordinates (x, y) = ((u - cx) / fx, (v - cy) / fy), r2 = x^2 + y^2:

    radial  = 1 + k1 r2 + k2 r2^2 + k3 r2^3 + k4 r2^4
    x_d     = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
    y_d     = y radial + p1 (r2 + 2 y^2) + 2 p2 x y

(OpenCV's k1, k2, p1, p2, k3; k4 is nerfstudio's fourth radial term, multiplying r^8.)

OPENCV_FISHEYE (equidistant, OpenCV's cv::fisheye), r = sqrt(x^2 + y^2), theta = atan(r):

    theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
    (x_d, y_d) = (x, y) theta_d / r

(only rays less than 90 degrees off the axis can be undistorted to a pinhole image).

`undistort_image` resamples by inverse mapping: every output pixel centre is a ray of the new
pinhole camera, the forward model says where that ray landed in the distorted image, and the
image is sampled there (bilinear for colour, nearest for depth and labels). No iteration is
needed for the resampling itself; `undistort_points` (Newton's method on the forward model,
vectorised over points) finds where the distorted image's border goes, which fixes the new
camera matrix.

Decision (the spec is silent): the output keeps the image size and principal point and scales
the focal lengths by one common factor s, the smallest for which every output pixel samples
inside the distorted image (OpenCV's alpha = 0: no invalid border, aspect ratio kept). For
pincushion distortion s > 1 (a slight zoom in), for barrel distortion s < 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class Distortion:
    """Lens coefficients (see module docstring). All zero with fisheye=False is a pinhole camera.

    fisheye=True selects the OPENCV_FISHEYE model (k1..k4; p1 = p2 = 0).
    """

    k1: float = 0.0
    k2: float = 0.0
    k3: float = 0.0
    k4: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    fisheye: bool = False

    def __post_init__(self) -> None:
        if self.fisheye and (self.p1 or self.p2):
            raise ValueError(f"distortion: the fisheye model has no tangential terms, got p1={self.p1}, p2={self.p2}")

    @property
    def is_zero(self) -> bool:
        return not self.fisheye and not any((self.k1, self.k2, self.k3, self.k4, self.p1, self.p2))


def _theta_poly(theta: torch.Tensor, d: Distortion) -> tuple[torch.Tensor, torch.Tensor]:
    """theta_d and d theta_d / d theta of the fisheye model."""
    t2 = theta * theta
    poly = 1.0 + t2 * (d.k1 + t2 * (d.k2 + t2 * (d.k3 + t2 * d.k4)))
    slope = 1.0 + t2 * (3.0 * d.k1 + t2 * (5.0 * d.k2 + t2 * (7.0 * d.k3 + t2 * 9.0 * d.k4)))
    return theta * poly, slope


def distort_points(xy: torch.Tensor, d: Distortion) -> torch.Tensor:
    """Apply the forward model to normalised coordinates [..., 2] -> distorted [..., 2]."""
    if d.fisheye:
        r = xy.norm(dim=-1, keepdim=True)
        theta_d, _ = _theta_poly(torch.atan(r), d)
        # theta_d / r -> 1 on the axis.
        return xy * torch.where(r > 1e-12, theta_d / r.clamp_min(1e-12), torch.ones_like(r))
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * (d.k3 + r2 * d.k4)))
    xd = x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x)
    yd = y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y
    return torch.stack([xd, yd], dim=-1)


def undistort_points(xy_d: torch.Tensor, d: Distortion, iterations: int = 20, tol: float = 1e-12) -> torch.Tensor:
    """Invert `distort_points` by Newton's method: distorted normalised [..., 2] -> undistorted.

    Starts from the distorted coordinates; converges in a handful of steps for the distortion
    of real lenses. float64 inside.
    """
    target = xy_d.double()
    if d.fisheye:
        # Radial only: solve theta_d(theta) = |xy_d| in one dimension, then r = tan(theta).
        r_d = target.norm(dim=-1, keepdim=True)
        theta = r_d.clone()
        for _ in range(iterations):
            value, slope = _theta_poly(theta, d)
            step = (value - r_d) / slope
            theta = theta - step
            if float(step.abs().max()) < tol:
                break
        theta = torch.where(theta < torch.pi / 2, theta, torch.full_like(theta, torch.nan))
        scale = torch.where(r_d > 1e-12, torch.tan(theta) / r_d.clamp_min(1e-12), torch.ones_like(r_d))
        return (target * scale).to(xy_d.dtype)
    xy = target.clone()
    for _ in range(iterations):
        x, y = xy[..., 0], xy[..., 1]
        r2 = x * x + y * y
        radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * (d.k3 + r2 * d.k4)))
        dradial = d.k1 + r2 * (2.0 * d.k2 + r2 * (3.0 * d.k3 + r2 * 4.0 * d.k4))  # d radial / d r2
        residual = distort_points(xy, d) - target
        # Jacobian of the forward model.
        j00 = radial + 2.0 * x * x * dradial + 2.0 * d.p1 * y + 6.0 * d.p2 * x
        j01 = 2.0 * x * y * dradial + 2.0 * d.p1 * x + 2.0 * d.p2 * y
        j10 = 2.0 * x * y * dradial + 2.0 * d.p1 * x + 2.0 * d.p2 * y
        j11 = radial + 2.0 * y * y * dradial + 6.0 * d.p1 * y + 2.0 * d.p2 * x
        det = j00 * j11 - j01 * j10
        step_x = (j11 * residual[..., 0] - j01 * residual[..., 1]) / det
        step_y = (-j10 * residual[..., 0] + j00 * residual[..., 1]) / det
        xy = xy - torch.stack([step_x, step_y], dim=-1)
        if float(residual.abs().max()) < tol:
            break
    return xy.to(xy_d.dtype)


def undistorted_camera(K: torch.Tensor, width: int, height: int, d: Distortion, samples: int = 256) -> torch.Tensor:
    """The new camera matrix [3, 3] of `undistort_image` (see module docstring)."""
    K = K.double()
    fx, fy, cx, cy = float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
    t = torch.linspace(0.0, 1.0, samples, dtype=torch.float64)
    # Outer edges of the distorted image (pixel boundaries, not centres).
    left = torch.stack([torch.zeros_like(t), t * height], -1)
    right = torch.stack([torch.full_like(t, float(width)), t * height], -1)
    top = torch.stack([t * width, torch.zeros_like(t)], -1)
    bottom = torch.stack([t * width, torch.full_like(t, float(height))], -1)

    def normalised(uv: torch.Tensor) -> torch.Tensor:
        xy_d = torch.stack([(uv[:, 0] - cx) / fx, (uv[:, 1] - cy) / fy], -1)
        xy = undistort_points(xy_d, d)
        if not bool(torch.isfinite(xy).all()) or float((distort_points(xy, d) - xy_d).abs().max()) > 1e-9:
            # Past the radius where the radial polynomial stops increasing there is no inverse.
            raise ValueError(f"distortion: {d} cannot be inverted over the whole image (too strong for its field of view)")
        return xy

    x_left = float(normalised(left)[:, 0].max())
    x_right = float(normalised(right)[:, 0].min())
    y_top = float(normalised(top)[:, 1].max())
    y_bottom = float(normalised(bottom)[:, 1].min())
    if not (x_left < 0.0 < x_right and y_top < 0.0 < y_bottom):
        raise ValueError("distortion: the principal point is not inside the undistorted image; cannot undistort")
    # Output pixel u maps to x = (u - cx) / (s fx); require x in [x_left, x_right] for u in [0, W].
    scale = max(-cx / (fx * x_left), (width - cx) / (fx * x_right), -cy / (fy * y_top), (height - cy) / (fy * y_bottom))
    K_new = K.clone()
    K_new[0, 0] = fx * scale
    K_new[1, 1] = fy * scale
    if K.shape == (3, 3):
        K_new[0, 1] = K[0, 1] * scale
    return K_new


def sampling_grid(K: torch.Tensor, K_new: torch.Tensor, width: int, height: int, d: Distortion) -> torch.Tensor:
    """Where each output pixel centre samples the distorted image, as grid_sample coordinates
    [1, H, W, 2] in [-1, 1] (align_corners=False, i.e. pixel edges at -1 and 1)."""
    K, K_new = K.double(), K_new.double()
    rows = torch.arange(height, dtype=torch.float64) + 0.5
    cols = torch.arange(width, dtype=torch.float64) + 0.5
    v, u = torch.meshgrid(rows, cols, indexing="ij")
    xy = torch.stack([(u - K_new[0, 2]) / K_new[0, 0], (v - K_new[1, 2]) / K_new[1, 1]], -1)
    xy_d = distort_points(xy, d)
    u_src = K[0, 0] * xy_d[..., 0] + K[0, 2]
    v_src = K[1, 1] * xy_d[..., 1] + K[1, 2]
    grid = torch.stack([2.0 * u_src / width - 1.0, 2.0 * v_src / height - 1.0], -1)
    return grid.float()[None]


def resample(image: torch.Tensor, grid: torch.Tensor, mode: str, channels_first: bool = False) -> torch.Tensor:
    """Sample [H, W], [H, W, C] (or [C, H, W] with channels_first, returned so) at `grid`
    [1, H', W', 2]; border values past the edge."""
    squeeze = image.ndim == 2
    dtype = image.dtype
    if squeeze:
        data = image[None]
    else:
        data = image if channels_first else image.permute(2, 0, 1)
    out = F.grid_sample(data[None].float(), grid, mode=mode, padding_mode="border", align_corners=False)[0]
    if squeeze:
        out = out[0]
    elif not channels_first:
        out = out.permute(1, 2, 0)
    if not dtype.is_floating_point:
        out = out.round().to(dtype)
    return out.contiguous()


def undistort_image(
    rgb: torch.Tensor,
    K: torch.Tensor,
    d: Distortion,
    depth: torch.Tensor | None = None,
    labels: torch.Tensor | None = None,
    *,
    grid: tuple[torch.Tensor, torch.Tensor] | None = None,
    channels_first: bool = False,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
    """Undistort one image and its depth / labels.

    Args:
        rgb: [H, W, 3] (or [3, H, W] with channels_first); K: [3, 3] of the distorted camera;
        d: coefficients;
        depth: [H, W] metres or None; labels: [H, W] int or None;
        grid: (K_new, sampling grid) from a previous call with the same camera, to reuse.

    Returns:
        (rgb in the input layout, K_new [3, 3] float32, depth or None, labels or None).
    """
    height, width = rgb.shape[1:3] if channels_first else rgb.shape[:2]
    if grid is None:
        K_new = undistorted_camera(K, width, height, d)
        grid = (K_new, sampling_grid(K, K_new, width, height, d))
    K_new, sample_at = grid
    rgb_out = resample(rgb, sample_at, "bilinear", channels_first)
    depth_out = None if depth is None else resample(depth, sample_at, "nearest")
    labels_out = None if labels is None else resample(labels, sample_at, "nearest")
    return rgb_out, K_new.float(), depth_out, labels_out
