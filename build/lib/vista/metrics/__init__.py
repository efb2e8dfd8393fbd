"""Image metrics (PSNR, SSIM, LPIPS) and object-search metrics (SR with Wilson intervals, TTR, SPL)."""

from vista.metrics.image import dssim_loss, psnr, ssim
from vista.metrics.lpips import lpips
from vista.metrics.search import SearchOutcome, SearchSummary, spl, success_rate, summarize_search, wilson_interval

__all__ = [
    "SearchOutcome",
    "SearchSummary",
    "dssim_loss",
    "lpips",
    "psnr",
    "spl",
    "ssim",
    "success_rate",
    "summarize_search",
    "wilson_interval",
]
