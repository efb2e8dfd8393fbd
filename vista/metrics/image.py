"""Image-quality metrics and the D-SSIM loss (differentiable torch).

Images follow the project convention: channels last, [H, W, C] or a batch [B, H, W, C], float
in [0, `max_value`]. All functions are plain torch, so they run on the images' device and are
differentiable (the trainer uses `dssim_loss` directly as a loss term).

Decisions where the references differ:
- SSIM uses an 11x11 Gaussian window with sigma 1.5, C1 = (0.01 L)^2, C2 = (0.03 L)^2 (Wang et
  al. 2004) and *valid* filtering: only windows that lie entirely inside the image are averaged
  (as in the original MATLAB code and `skimage` with `gaussian_weights=True` once cropped), so
  images need at least 11x11 pixels (not Inria's zero padding: docs/decisions.md,
  vista/metrics/image.py).
- SSIM is computed per channel and averaged over channels and window positions.
- PSNR is 10 log10(max_value^2 / MSE) with the MSE over all pixels and channels of one image;
  a perfect match gives +inf.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

__all__ = ["psnr", "ssim", "dssim_loss", "gaussian_window"]

WINDOW_SIZE = 11
WINDOW_SIGMA = 1.5


def gaussian_window(
    size: int = WINDOW_SIZE,
    sigma: float = WINDOW_SIGMA,
    *,
    device="cpu",
    dtype=torch.float32,
) -> torch.Tensor:
    """Normalised 1-D Gaussian weights [size] centred on the middle tap."""
    if size < 1 or size % 2 == 0:
        raise ValueError(f"size: expected a positive odd window size, got {size}")
    if not (sigma > 0 and math.isfinite(sigma)):
        raise ValueError(f"sigma: expected a positive finite number, got {sigma!r}")
    offsets = torch.arange(size, device=device, dtype=dtype) - (size - 1) / 2
    weights = torch.exp(-(offsets**2) / (2.0 * sigma * sigma))
    return weights / weights.sum()


def _as_batch(image: torch.Tensor, target: torch.Tensor, name: str) -> tuple[torch.Tensor, torch.Tensor, bool]:
    """Check a pair of images and return them as [B, C, H, W] plus whether the input was batched."""
    if not isinstance(image, torch.Tensor):
        image = torch.as_tensor(image, dtype=torch.float32)
    if not isinstance(target, torch.Tensor):
        target = torch.as_tensor(target, dtype=torch.float32)
    target = target.to(device=image.device)
    if image.ndim not in (3, 4):
        raise ValueError(f"{name}: image: expected shape [H, W, C] or [B, H, W, C], got {list(image.shape)}")
    if image.shape != target.shape:
        raise ValueError(f"{name}: target: expected the image's shape {list(image.shape)}, got {list(target.shape)}")
    batched = image.ndim == 4
    if not batched:
        image, target = image[None], target[None]
    if not image.is_floating_point():
        image = image.float()
    target = target.to(dtype=image.dtype)
    return image.permute(0, 3, 1, 2), target.permute(0, 3, 1, 2), batched


def psnr(image, target, max_value: float = 1.0) -> torch.Tensor:
    """Peak signal-to-noise ratio in dB.

    Args:
        image, target: [H, W, C] or [B, H, W, C], same shape.
        max_value: the largest possible pixel value (1 for images in [0, 1]).

    Returns:
        A scalar tensor for one image, or [B] for a batch.
    """
    if not (max_value > 0):
        raise ValueError(f"max_value: expected a positive number, got {max_value!r}")
    x, y, batched = _as_batch(image, target, "psnr")
    mse = ((x - y) ** 2).flatten(1).mean(dim=1)
    out = 10.0 * torch.log10(max_value**2 / mse)
    return out if batched else out[0]


def ssim(
    image,
    target,
    max_value: float = 1.0,
    window_size: int = WINDOW_SIZE,
    sigma: float = WINDOW_SIGMA,
) -> torch.Tensor:
    """Structural similarity (Gaussian window, valid filtering), differentiable.

    Args:
        image, target: [H, W, C] or [B, H, W, C], same shape, H and W >= `window_size`.
        max_value: dynamic range L of the pixel values.

    Returns:
        A scalar tensor for one image, or [B] for a batch: the mean SSIM over channels and
        window positions.
    """
    x, y, batched = _as_batch(image, target, "ssim")
    height, width = x.shape[-2:]
    if height < window_size or width < window_size:
        raise ValueError(f"ssim: image: expected at least {window_size}x{window_size} pixels, got {height}x{width}")
    channels = x.shape[1]
    taps = gaussian_window(window_size, sigma, device=x.device, dtype=x.dtype)
    # The five local moments are filtered together: one separable pass (row, then column) over
    # 5C channels, one group per channel.
    groups = 5 * channels
    row = taps.view(1, 1, 1, window_size).expand(groups, 1, 1, window_size)
    col = taps.view(1, 1, window_size, 1).expand(groups, 1, window_size, 1)
    stacked = torch.cat([x, y, x * x, y * y, x * y], dim=1)
    blurred = F.conv2d(F.conv2d(stacked, row, groups=groups), col, groups=groups)
    mu_x, mu_y, xx, yy, xy = blurred.split(channels, dim=1)
    sigma_xx = xx - mu_x * mu_x
    sigma_yy = yy - mu_y * mu_y
    sigma_xy = xy - mu_x * mu_y
    c1 = (0.01 * max_value) ** 2
    c2 = (0.03 * max_value) ** 2
    numerator = (2.0 * mu_x * mu_y + c1) * (2.0 * sigma_xy + c2)
    denominator = (mu_x * mu_x + mu_y * mu_y + c1) * (sigma_xx + sigma_yy + c2)
    out = (numerator / denominator).flatten(1).mean(dim=1)
    return out if batched else out[0]


def dssim_loss(image, target, max_value: float = 1.0) -> torch.Tensor:
    """The D-SSIM loss term 1 - SSIM (scalar; the mean over a batch)."""
    return 1.0 - ssim(image, target, max_value=max_value).mean()
