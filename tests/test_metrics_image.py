"""PSNR / SSIM / D-SSIM against independent numpy computations."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from numpy.lib.stride_tricks import sliding_window_view

from vista.metrics.image import dssim_loss, gaussian_window, psnr, ssim


@pytest.fixture(autouse=True)
def _one_torch_thread():
    # Tiny tensors on a shared 2-core machine: torch's thread pool only adds contention.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _numpy_ssim(x: np.ndarray, y: np.ndarray, max_value: float = 1.0, size: int = 11, sigma: float = 1.5) -> float:
    """Direct SSIM: for every window fully inside the image, weighted statistics with the 2-D
    Gaussian window (no separable filtering), averaged over windows and channels."""
    offsets = np.arange(size) - (size - 1) / 2
    g = np.exp(-(offsets[:, None] ** 2 + offsets[None, :] ** 2) / (2 * sigma**2))
    g /= g.sum()
    c1, c2 = (0.01 * max_value) ** 2, (0.03 * max_value) ** 2
    values = []
    for c in range(x.shape[2]):
        wx = sliding_window_view(x[:, :, c].astype(np.float64), (size, size))
        wy = sliding_window_view(y[:, :, c].astype(np.float64), (size, size))
        mx = (wx * g).sum(axis=(-1, -2))
        my = (wy * g).sum(axis=(-1, -2))
        vx = (g * (wx - mx[..., None, None]) ** 2).sum(axis=(-1, -2))
        vy = (g * (wy - my[..., None, None]) ** 2).sum(axis=(-1, -2))
        cxy = (g * (wx - mx[..., None, None]) * (wy - my[..., None, None])).sum(axis=(-1, -2))
        s = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx**2 + my**2 + c1) * (vx + vy + c2))
        values.append(s)
    return float(np.mean(values))


def test_gaussian_window_matches_closed_form():
    taps = gaussian_window(11, 1.5).double().numpy()
    offsets = np.arange(11) - 5.0
    expected = np.exp(-(offsets**2) / 4.5)
    np.testing.assert_allclose(taps, expected / expected.sum(), rtol=1e-6)


def test_psnr_closed_form():
    rng = np.random.default_rng(0)
    target = rng.uniform(0, 1, (20, 30, 3)).astype(np.float32)
    image = np.clip(target + rng.normal(0, 0.05, target.shape), 0, 1).astype(np.float32)
    mse = np.mean((image.astype(np.float64) - target) ** 2)
    assert float(psnr(image, target)) == pytest.approx(10 * np.log10(1.0 / mse), rel=1e-5)
    # A constant offset of 0.1 gives MSE 0.01: exactly 20 dB, and 20 + 20 log10(2) for range 2.
    offset = torch.full((8, 9, 3), 0.1)
    assert float(psnr(offset, torch.zeros_like(offset))) == pytest.approx(20.0, abs=1e-4)
    assert float(psnr(offset, torch.zeros_like(offset), max_value=2.0)) == pytest.approx(20 + 20 * np.log10(2), abs=1e-4)


def test_psnr_batched_is_per_image():
    rng = np.random.default_rng(1)
    a = torch.as_tensor(rng.uniform(0, 1, (3, 12, 14, 3)), dtype=torch.float32)
    b = torch.as_tensor(rng.uniform(0, 1, (3, 12, 14, 3)), dtype=torch.float32)
    batched = psnr(a, b)
    assert batched.shape == (3,)
    for i in range(3):
        assert float(batched[i]) == pytest.approx(float(psnr(a[i], b[i])), rel=1e-6)


@pytest.mark.parametrize("channels", [1, 3])
def test_ssim_matches_direct_numpy(channels):
    rng = np.random.default_rng(2)
    target = rng.uniform(0, 1, (24, 31, channels))
    # Structured image: smooth pattern plus noise, so the statistics are not trivial.
    rows, cols = np.mgrid[0:24, 0:31]
    pattern = 0.5 + 0.4 * np.sin(rows / 3.0)[..., None] * np.cos(cols / 4.0)[..., None]
    target = 0.5 * target + 0.5 * pattern
    image = np.clip(target + rng.normal(0, 0.1, target.shape), 0, 1)
    got = float(ssim(torch.as_tensor(image, dtype=torch.float32), torch.as_tensor(target, dtype=torch.float32)))
    assert got == pytest.approx(_numpy_ssim(image, target), abs=2e-5)
    assert got < 0.95  # the noisy image is measurably dissimilar


def test_ssim_identity_and_range():
    rng = np.random.default_rng(3)
    image = torch.as_tensor(rng.uniform(0, 1, (16, 16, 3)), dtype=torch.float32)
    assert float(ssim(image, image)) == pytest.approx(1.0, abs=1e-6)
    assert float(dssim_loss(image, image)) == pytest.approx(0.0, abs=1e-6)
    scaled = image * 255.0
    noisy = (image + 0.05 * torch.as_tensor(rng.normal(size=image.shape), dtype=torch.float32)) * 255.0
    # SSIM is invariant to the dynamic range when max_value follows it.
    assert float(ssim(noisy, scaled, max_value=255.0)) == pytest.approx(float(ssim(noisy / 255.0, image)), abs=1e-5)


def test_dssim_gradient_matches_finite_differences():
    rng = np.random.default_rng(4)
    target = torch.as_tensor(rng.uniform(0, 1, (12, 13, 2)), dtype=torch.float64)
    image = torch.tensor(rng.uniform(0, 1, (12, 13, 2)), dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: dssim_loss(x, target), (image,), eps=1e-6, atol=1e-6)


def test_bad_inputs_name_the_argument():
    image = torch.zeros(16, 16, 3)
    with pytest.raises(ValueError, match="target"):
        ssim(image, torch.zeros(16, 15, 3))
    with pytest.raises(ValueError, match="image"):
        psnr(torch.zeros(16, 16), torch.zeros(16, 16))
    with pytest.raises(ValueError, match="11x11"):
        ssim(torch.zeros(8, 16, 3), torch.zeros(8, 16, 3))
    with pytest.raises(ValueError, match="max_value"):
        psnr(image, image, max_value=0.0)
