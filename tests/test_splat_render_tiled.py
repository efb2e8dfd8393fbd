"""Tiled forward kernels (vista_kernels/splat_raster_tiled.py) against the thread-per-pixel
kernels (vista_kernels/splat_raster.py) and the dense torch twin (vista.splat.reference).

cpu_lanes=256 sets wp.config.enable_cpu_blocks, so on CPU a block runs as 256 cooperative
fibers with 256-Gaussian shared batches and the block-wide early stop, as on a GPU; with
cpu_lanes=1 Warp runs every block as one thread (batches of one Gaussian).
"""

from __future__ import annotations

import pytest
import torch
import warp as wp

from tests.helpers import all_devices
from tests.splat_helpers import OUTPUTS, assert_outputs_close, random_scene, raw_forward, relative_error, render_both
from vista.splat import renderer
from vista.splat.renderer import RasterSettings, fisher_diagonal

LANES = [1, 256]


def use_lanes(device, cpu_lanes, monkeypatch):
    """CPU block width for the test; the tiled kernels run on CPU even with one-lane blocks
    (where the renderer would pick the pixel kernels), so that path is checked too."""
    if cpu_lanes > 1:
        if device != "cpu":
            pytest.skip("CPU fibers only")
        monkeypatch.setattr(wp.config, "enable_cpu_blocks", True)
    monkeypatch.setattr(renderer, "_tiled", lambda settings, _device: settings.tiled_forward)


def assert_same_kernel_outputs(old, new):
    assert set(old) == set(new)
    assert torch.equal(old["last"].cpu(), new["last"].cpu()), "last contributor differs"
    for name, a in old.items():
        if name == "last":
            continue
        err = float((a - new[name]).abs().max())
        assert err < 1e-5, f"{name}: max abs difference {err}"


@all_devices
@pytest.mark.parametrize("cpu_lanes", LANES)
@pytest.mark.parametrize("n_features", [None, 0, 20, 40, 384])
def test_tiled_kernels_match_pixel_kernels(device, cpu_lanes, n_features, monkeypatch):
    use_lanes(device, cpu_lanes, monkeypatch)
    tensors, cams = random_scene(n=200, width=64 + 5, height=48 - 3, n_features=n_features,
                                                      seed=4, device=device)
    tensors["opacities"] = torch.where(torch.arange(200, device=device) % 2 == 0, 0.97, tensors["opacities"])
    scene = (tensors, cams)
    old, _ = raw_forward(scene, False)
    new, _ = raw_forward(scene, True)
    assert float(old["t_final"].min()) < 1e-3  # some pixels saturate: the stop rule is exercised
    assert_same_kernel_outputs(old, new)


@all_devices
@pytest.mark.parametrize("cpu_lanes", LANES)
def test_tiled_kernels_long_lists_and_block_stop(device, cpu_lanes, monkeypatch):
    """Tile lists longer than one 256-Gaussian batch, and tiles whose pixels all saturate early
    (the block-wide stop), on an image of 3 x 3 partial tiles."""
    use_lanes(device, cpu_lanes, monkeypatch)
    tensors, cams = random_scene(n=1500, width=37, height=35, n_features=16, seed=6,
                                                      device=device)
    # An opaque wall of 7 x 7 wide Gaussians in front of the cloud saturates every pixel early.
    grid = torch.linspace(-1.5, 1.5, 7, device=device)
    wall = torch.stack([*torch.meshgrid(grid, grid, indexing="ij"), torch.full((7, 7), 1.5, device=device)], -1)
    extra = {"means": wall.reshape(-1, 3), "quats": torch.tensor([[1.0, 0, 0, 0]], device=device).expand(49, 4),
             "scales": torch.full((49, 3), 0.6, device=device), "opacities": torch.full((49,), 0.98, device=device),
             "colors": torch.rand(49, 3, device=device), "features": torch.randn(49, 16, device=device)}
    for name, value in extra.items():
        tensors[name] = torch.cat([tensors[name], value])
    scene = (tensors, cams)
    old, bins = raw_forward(scene, False)
    new, _ = raw_forward(scene, True)
    ranges = bins.ranges.cpu().long()
    assert int((ranges[:, 1] - ranges[:, 0]).max()) > 2 * 256
    width, height = cams.size
    rows, cols = torch.meshgrid(torch.arange(height), torch.arange(width), indexing="ij")
    pixel_tile = (rows // 16) * ((width + 15) // 16) + cols // 16
    block_last = torch.zeros(bins.n_tiles, dtype=torch.long).scatter_reduce(
        0, pixel_tile.reshape(-1), old["last"].cpu().reshape(-1).long(), "amax", include_self=False
    )
    # Some tile's pixels all stop more than a batch before its list ends: the block vote skips work.
    assert bool(((ranges[:, 1] - block_last) > 256).any())
    assert_same_kernel_outputs(old, new)


@all_devices
@pytest.mark.parametrize("cpu_lanes", LANES)
@pytest.mark.parametrize("sh_degree", [None, 0, 1, 3])
@pytest.mark.parametrize("n_features", [0, 20, 384])
def test_tiled_forward_matches_reference_and_old_path(device, cpu_lanes, sh_degree, n_features, monkeypatch):
    use_lanes(device, cpu_lanes, monkeypatch)
    scene = random_scene(n=200, width=64 + 3, height=48 + 7, sh_degree=sh_degree, n_features=n_features, seed=2,
                         device=device)
    _, new, ref = render_both(*scene, settings=RasterSettings(tiled_forward=True))
    assert float(ref.alpha.max()) > 0.9
    assert_outputs_close(new, ref)
    _, old, _ = render_both(*scene, settings=RasterSettings(tiled_forward=False))
    for name in OUTPUTS:
        a, b = getattr(old, name), getattr(new, name)
        assert a.shape == b.shape, name
        err = float((a - b).abs().max()) if a.numel() else 0.0
        assert err < 1e-5, f"{name}: max abs difference {err}"


@all_devices
@pytest.mark.parametrize("cpu_lanes", LANES)
@pytest.mark.parametrize("reduced", [False, True])
def test_backward_after_tiled_forward_matches_reference(device, cpu_lanes, reduced, monkeypatch):
    use_lanes(device, cpu_lanes, monkeypatch)
    settings = RasterSettings(tiled_forward=True, reduced_backward=reduced)
    scene = random_scene(n=120, width=40, height=30, sh_degree=2, n_features=20, seed=9, device=device)
    tensors, ours, ref = render_both(*scene, grad=True, settings=settings)
    gen = torch.Generator().manual_seed(3)
    cots = [torch.randn(getattr(ref, k).shape, generator=gen).to(device) for k in OUTPUTS]
    params = list(tensors.values())
    grads_a = torch.autograd.grad(sum((getattr(ours, k) * c).sum() for k, c in zip(OUTPUTS, cots)), params)
    grads_b = torch.autograd.grad(sum((getattr(ref, k) * c).sum() for k, c in zip(OUTPUTS, cots)), params)
    for name, a, b in zip(tensors, grads_a, grads_b):
        assert relative_error(a, b) < 1e-3, f"{name}: relative error {relative_error(a, b)}"


@all_devices
@pytest.mark.parametrize("cpu_lanes", LANES)
def test_fisher_same_with_either_forward(device, cpu_lanes, monkeypatch):
    use_lanes(device, cpu_lanes, monkeypatch)
    tensors, cams = random_scene(n=150, width=45, height=33, sh_degree=1, n_features=None,
                                                      seed=5, device=device)
    args = (tensors["means"], tensors["quats"], tensors["scales"], tensors["opacities"], tensors["colors"], cams)
    results = {}
    for tiled in (False, True):
        results[tiled] = fisher_diagonal(*args, background=tensors["background"],
                                         settings=RasterSettings(tiled_forward=tiled))
    for name, a in results[False].items():
        b = results[True][name]
        assert float(a.abs().max()) > 0, name
        assert relative_error(b, a) < 1e-5, f"{name}: relative difference {relative_error(b, a)}"


def test_default_kernel_choice(monkeypatch):
    """Tiled on CUDA; on CPU only with cooperative CPU blocks; never with tiled_forward off."""
    on, off = RasterSettings(tiled_forward=True), RasterSettings(tiled_forward=False)
    assert RasterSettings().tiled_forward is True
    monkeypatch.setattr(wp.config, "enable_cpu_blocks", False)
    assert renderer._tiled(on, "cuda:0") and not renderer._tiled(on, "cpu")
    monkeypatch.setattr(wp.config, "enable_cpu_blocks", True)
    assert renderer._tiled(on, "cpu")
    assert not renderer._tiled(off, "cuda:0") and not renderer._tiled(off, "cpu")
