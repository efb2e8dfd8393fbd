"""Image metrics (PSNR, SSIM, LPIPS) and exploration metrics (SR, TTR, SPL)."""
