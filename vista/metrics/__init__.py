"""Image metrics (PSNR, SSIM, LPIPS) and exploration metrics (SR, TTR, SPL)."""

from vista.metrics.image import dssim_loss, psnr, ssim
from vista.metrics.lpips import lpips

__all__ = ["dssim_loss", "lpips", "psnr", "ssim"]
