"""Tiled backward kernels (vista_kernels/splat_backward_tiled.py) against the per-pixel backward
(vista_kernels/splat_backward.py, splat_fisher.py) and the dense torch twin (vista.splat.reference).

On CPU the tiled kernels need wp.config.enable_cpu_blocks (a block runs as 256 cooperative
fibers, as on a GPU), which `tiled_backward` sets; on CUDA they run as they would in training.
"""

from __future__ import annotations

import pytest
import torch
import warp as wp

from tests.helpers import all_devices
from tests.splat_helpers import random_scene, raw_forward, relative_error, render_both
from vista.splat import renderer
from vista.splat.renderer import RasterSettings, fisher_diagonal
from vista_kernels import splat_backward_tiled as sbt

OUTPUTS = ("rgb", "depth", "alpha", "features")
INPUTS = ("means", "quats", "scales", "opacities", "colors", "features", "background")


def tiled_backward(device, monkeypatch, on=True) -> RasterSettings:
    """The settings with the tiled backward on or off (cooperative CPU blocks on the CPU)."""
    if device == "cpu":
        monkeypatch.setattr(wp.config, "enable_cpu_blocks", True)
    return RasterSettings(tiled_backward=on)


def gradients(scene, outputs, seed=3, settings=None):
    """{input: (kernel gradient, torch-twin gradient)} of sum_k <out_k, random cotangent_k>."""
    tensors, ours, ref = render_both(*scene, grad=True, settings=settings)
    gen = torch.Generator().manual_seed(seed)
    device = tensors["means"].device
    cots = {k: torch.randn(getattr(ref, k).shape, generator=gen).to(device) for k in OUTPUTS}
    names = [k for k in INPUTS if tensors[k] is not None]
    params = [tensors[k] for k in names]
    loss_a = sum((getattr(ours, k) * cots[k]).sum() for k in outputs)
    loss_b = sum((getattr(ref, k) * cots[k]).sum() for k in outputs)
    grads_a = torch.autograd.grad(loss_a, params, allow_unused=True)
    grads_b = torch.autograd.grad(loss_b, params, allow_unused=True)
    zero = torch.zeros(())
    return {n: (zero if a is None else a, zero if b is None else b) for n, a, b in zip(names, grads_a, grads_b)}


def assert_gradients_agree(pixel, tiled, check_reference=True):
    """Tiled vs per-pixel kernels (same maths, other summation order) and vs the torch twin."""
    for name, (a_tiled, ref) in tiled.items():
        a_pixel = pixel[name][0]
        assert relative_error(a_tiled, a_pixel) < 2e-5, f"{name}: tiled vs pixel {relative_error(a_tiled, a_pixel)}"
        if check_reference:
            assert relative_error(a_tiled, ref) < 1e-3, f"{name}: tiled vs reference {relative_error(a_tiled, ref)}"


def both_backwards(scene, outputs, device, monkeypatch):
    pixel = gradients(scene, outputs, settings=tiled_backward(device, monkeypatch, on=False))
    return pixel, gradients(scene, outputs, settings=tiled_backward(device, monkeypatch, on=True))


def scene_with_culled(device, n_features=20):
    """Partial border tiles (37 x 35), SH colours, half the Gaussians nearly opaque (pixels
    saturate) and six culled ones (behind the camera, before the near plane, off screen)."""
    tensors, cams = random_scene(n=260, width=37, height=35, sh_degree=2, n_features=n_features,
                                             seed=11, device=device)
    tensors["opacities"] = torch.where(torch.arange(260, device=device) % 2 == 0, 0.97, tensors["opacities"])
    means = tensors["means"].clone()
    means[:6] = torch.tensor([[0.0, 0.0, -2.0], [0.5, 0.1, -0.4], [0.0, 0.0, -0.295], [40.0, 0.0, 4.0],
                              [0.0, -30.0, 3.0], [-25.0, 25.0, 2.0]], device=device)
    tensors["means"] = means
    return tensors, cams


@all_devices
@pytest.mark.parametrize("outputs", [OUTPUTS, ("rgb",), ("depth",), ("alpha",), ("features",)],
                         ids=["all", "rgb", "depth", "alpha", "features-only"])
def test_tiled_backward_matches_pixel_backward_and_reference(device, outputs, monkeypatch):
    scene = scene_with_culled(device)
    pixel, tiled = both_backwards(scene, outputs, device, monkeypatch)
    assert float(render_both(*scene)[2].alpha.max()) > 0.99  # saturated pixels: early stops
    for name in ("means", "quats", "scales", "opacities"):
        grad = tiled[name][0]
        assert float(grad[6:].abs().max()) > 0, name
        assert float(grad[:6].abs().max()) == 0.0, f"{name}: culled Gaussians got a gradient"
    if "features" in outputs:
        assert float(tiled["features"][0].abs().max()) > 0
    if "rgb" in outputs:
        assert float(tiled["colors"][0].abs().max()) > 0
    assert_gradients_agree(pixel, tiled)


@all_devices
def test_tiled_backward_long_lists_saturation_and_empty_tiles(device, monkeypatch):
    """Tile lists walked over several 256-entry batches, pixels stopped early by an opaque wall
    over the left of the image, and empty tiles on the right (4 x 3 tiles, the last row and
    column partial)."""
    tensors, cams = random_scene(n=3000, width=61, height=37, n_features=16, seed=6,
                                                      device=device)
    width, height = cams.size
    viewmat, K = cams.w2c[0], cams.K
    cam = tensors["means"] @ viewmat[:3, :3].T + viewmat[:3, 3]
    keep = K[0, 0] * cam[:, 0] / cam[:, 2] + K[0, 2] < 30  # 3-sigma boxes stay left of column 48
    tensors = {k: (v[keep] if v is not None and v.ndim and v.shape[0] == 3000 else v) for k, v in tensors.items()}
    tensors["opacities"] = tensors["opacities"] * 0.3  # long lists without saturation ...
    # Two layers of 3 x 5 opaque Gaussians, about 4 to 18 px from the left edge.
    grid = torch.meshgrid(torch.tensor([-1.2, -0.9, -0.6]), torch.linspace(-0.55, 0.55, 5), torch.tensor([2.0, 2.05]),
                          indexing="ij")
    wall = torch.stack(grid, -1).reshape(-1, 3).to(device)
    n_wall = wall.shape[0]
    extra = {"means": wall, "quats": torch.tensor([[1.0, 0, 0, 0]], device=device).expand(n_wall, 4),
             "scales": torch.full((n_wall, 3), 0.25, device=device),
             "opacities": torch.full((n_wall,), 0.98, device=device),
             "colors": torch.rand(n_wall, 3, generator=torch.Generator().manual_seed(1)).to(device),
             "features": torch.randn(n_wall, 16, generator=torch.Generator().manual_seed(2)).to(device)}
    for name, value in extra.items():  # ... except behind the wall, where pixels saturate
        tensors[name] = torch.cat([tensors[name], value])
    scene = (tensors, cams)

    out, bins = raw_forward(scene, False)
    ranges = bins.ranges.cpu().long()
    last = out["last"].cpu().long()
    tile_rows, tile_cols = torch.meshgrid(torch.arange(height) // 16, torch.arange(width) // 16, indexing="ij")
    pixel_tile = (tile_rows * ((width + 15) // 16) + tile_cols).reshape(-1)
    block_stop = torch.zeros(bins.n_tiles, dtype=torch.long).scatter_reduce(
        0, pixel_tile, last.reshape(-1), "amax", include_self=False)
    assert int((block_stop - ranges[:, 0]).max()) > 2 * 256  # several batches walked in a tile
    stopped = (out["t_final"].cpu() < 1e-3) & (last < ranges[pixel_tile, 1].reshape(height, width))
    assert int(stopped.sum()) > 20  # saturated pixels whose list goes on behind their `last`
    assert bool((ranges[:, 0] == ranges[:, 1]).any())  # empty tiles

    pixel, tiled = both_backwards(scene, OUTPUTS, device, monkeypatch)
    for name in ("means", "opacities", "colors", "features"):
        assert float(tiled[name][0].abs().max()) > 0, name
    assert_gradients_agree(pixel, tiled)


@all_devices
@pytest.mark.parametrize("n_features", [16, 32, 48, 64])
def test_tiled_feature_backward_channel_groups(device, n_features, monkeypatch):
    """One to four 16-channel groups (the tiled backward's group width), each its own block."""
    scene = random_scene(n=150, width=35, height=19, n_features=n_features, seed=n_features, device=device)
    pixel, tiled = both_backwards(scene, ("features",), device, monkeypatch)
    assert float(tiled["features"][0].abs().max()) > 0
    assert float(tiled["opacities"][0].abs().max()) > 0  # the alpha path of the feature loss
    assert_gradients_agree(pixel, tiled)


@all_devices
@pytest.mark.parametrize("sh_degree", [None, 1])
def test_tiled_fisher_matches_pixel_fisher(device, sh_degree, monkeypatch):
    tensors, cams = random_scene(n=180, width=45, height=33, sh_degree=sh_degree,
                                                      n_features=None, seed=5, device=device)
    args = (tensors["means"], tensors["quats"], tensors["scales"], tensors["opacities"], tensors["colors"], cams)
    results = {}
    for on in (False, True):
        settings = tiled_backward(device, monkeypatch, on=on)
        results[on] = fisher_diagonal(*args, background=tensors["background"], settings=settings)
    for name, a in results[False].items():
        b = results[True][name]
        assert float(a.abs().max()) > 0, name
        assert relative_error(b, a) < 2e-5, f"{name}: relative difference {relative_error(b, a)}"


@wp.kernel
def _check_footprints(
    means2d: wp.array(dtype=wp.vec2),
    conics: wp.array(dtype=wp.vec3),
    opacities: wp.array(dtype=float),
    width: int,
    height: int,
    tiles_x: int,
    counts: wp.array(dtype=int),
):
    """counts += (used pixels, used pixels outside their footprint, skipped pixels)."""
    g, tile, lane = wp.tid()
    ty = tile // tiles_x
    tile_x0 = (tile - ty * tiles_x) * 16
    tile_y0 = ty * 16
    col = tile_x0 + lane % 16
    row = tile_y0 + lane // 16
    if col >= width or row >= height:
        return
    m = means2d[g]
    con = conics[g]
    o = opacities[g]
    r = sbt.footprint_rect(m[0], m[1], con[0], con[1], con[2], o, wp.min(15, width - 1 - tile_x0),
                           wp.min(15, height - 1 - tile_y0), tile_x0, tile_y0)
    q = sbt.GaussianGeometry(m[0], m[1], con[0], con[1], con[2], o)
    _alpha, _vis, _dx, _dy, used = sbt.alpha_terms(q, float(col) + 0.5, float(row) + 0.5)
    inside = sbt.in_footprint(r, float(lane % 16), float(lane // 16))
    if used:
        wp.atomic_add(counts, 0, 1)
        if not inside:
            wp.atomic_add(counts, 1, 1)
    if not inside:
        wp.atomic_add(counts, 2, 1)


@all_devices
def test_footprint_contains_every_composited_pixel(device):
    """Brute force over every (Gaussian, pixel): no pixel where a Gaussian passes the alpha test
    lies outside its footprint rectangle, for round, elongated (up to 40:1, and beyond the
    elongation limit), tiny, huge, faint (opacity just above 1/255) and opaque Gaussians; and
    the rectangles skip most pixels, which is what the tiled kernels gain."""
    gen = torch.Generator().manual_seed(0)
    n, width, height = 3000, 45, 37
    angle = torch.rand(n, generator=gen) * torch.pi
    major = torch.exp(torch.empty(n).uniform_(-1.5, 3.5, generator=gen))  # std 0.2 .. 33 px
    ratio = torch.exp(torch.empty(n).uniform_(0.0, 5.0, generator=gen))  # 1:1 .. 150:1
    minor = major / ratio
    rot = torch.stack([torch.cos(angle), -torch.sin(angle), torch.sin(angle), torch.cos(angle)], -1).view(n, 2, 2)
    cov = rot @ torch.diag_embed(torch.stack([major, minor], -1) ** 2) @ rot.transpose(1, 2)
    cov = cov + 0.3 * torch.eye(2)  # the projection's blur, as splat_project adds it
    inv = torch.linalg.inv(cov.double()).float()
    conics = torch.stack([inv[:, 0, 0], inv[:, 0, 1], inv[:, 1, 1]], -1)
    means2d = torch.rand(n, 2, generator=gen) * torch.tensor([width + 20.0, height + 20.0]) - 10.0
    opacities = torch.rand(n, generator=gen)
    opacities[: n // 4] = 1.0 / 255.0 * (1.0 + torch.rand(n // 4, generator=gen) * 1e-3)  # at the threshold
    opacities[n // 4: n // 3] = 0.99
    tiles_x, tiles_y = (width + 15) // 16, (height + 15) // 16
    counts = wp.zeros(3, dtype=int, device=device)
    arrays = [wp.from_torch(t.to(device).contiguous(), dtype=dtype)
              for t, dtype in ((means2d, wp.vec2), (conics, wp.vec3), (opacities, wp.float32))]
    wp.launch(_check_footprints, dim=(n, tiles_x * tiles_y, 256), inputs=[*arrays, width, height, tiles_x],
              outputs=[counts], device=device)
    used, outside, skipped = counts.numpy().tolist()
    assert used > 10_000
    assert outside == 0, f"{outside} composited (Gaussian, pixel) pairs outside the footprint"
    assert skipped > 0.8 * n * width * height


def test_tiled_backward_selection(monkeypatch):
    """Off by default; when on, used on CUDA and on CPU only with cooperative CPU blocks, whose
    absence the launch refuses rather than reduce over one-lane blocks."""
    assert RasterSettings().tiled_backward is False
    on, off = RasterSettings(tiled_backward=True), RasterSettings(tiled_backward=False)
    monkeypatch.setattr(wp.config, "enable_cpu_blocks", False)
    assert renderer._tiled_backward(on, "cuda:0") and not renderer._tiled_backward(on, "cpu")
    with pytest.raises(RuntimeError, match="enable_cpu_blocks"):
        renderer._launch_tiled_backward(sbt.rasterize_pixels_backward_tiled, (1, 256), [], [], "cpu")
    monkeypatch.setattr(wp.config, "enable_cpu_blocks", True)
    assert renderer._tiled_backward(on, "cpu")
    assert not renderer._tiled_backward(off, "cuda:0") and not renderer._tiled_backward(off, "cpu")
