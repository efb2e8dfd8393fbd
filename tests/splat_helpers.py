"""Shared pieces of the rasterizer tests: random scenes, the kernel / twin pair, error measures."""

from __future__ import annotations

import torch

from vista import device as vista_device
from vista.cameras import Cameras
from vista.splat import renderer
from vista.splat.inputs import prepare_inputs
from vista.splat.reference import rasterize_reference
from vista.splat.renderer import rasterize
from vista.splat.tiles import bin_tiles

OUTPUTS = ("rgb", "depth", "alpha", "features")


def random_scene(n=200, width=64, height=48, sh_degree=None, n_features=5, seed=0, device="cpu"):
    """(tensors, cams): random Gaussians in front of one camera (a Cameras of length 1) looking
    down +z, some partly off screen."""
    gen = torch.Generator().manual_seed(seed)
    means = torch.randn(n, 3, generator=gen) * torch.tensor([1.2, 0.9, 0.6]) + torch.tensor([0.0, 0.0, 4.0])
    quats = torch.randn(n, 4, generator=gen)
    scales = torch.rand(n, 3, generator=gen) * 0.2 + 0.02
    opacities = torch.rand(n, generator=gen) * 0.9 + 0.05
    if sh_degree is None:
        colors = torch.rand(n, 3, generator=gen)
    else:
        colors = torch.randn(n, (sh_degree + 1) ** 2, 3, generator=gen) * 0.3
    features = torch.randn(n, n_features, generator=gen) if n_features is not None else None
    background = torch.rand(3, generator=gen)
    c2w = torch.eye(4)
    c2w[:3, 3] = torch.tensor([-0.1, 0.2, -0.3])  # world-to-camera: a shift by (0.1, -0.2, 0.3)
    focal = 0.9 * width
    K = torch.tensor([[focal, 0.0, width / 2], [0.0, focal, height / 2], [0.0, 0.0, 1.0]])
    tensors = dict(means=means, quats=quats, scales=scales, opacities=opacities, colors=colors,
                   features=features, background=background)
    tensors = {k: None if v is None else v.to(device) for k, v in tensors.items()}
    return tensors, Cameras(K.to(device), c2w.to(device), width, height)


def render_both(tensors, cams, grad=False, settings=None, **kwargs):
    """(tensors, Warp render with `settings`, torch-twin render) of one scene."""
    if grad:
        tensors = {k: None if v is None else v.clone().requires_grad_(True) for k, v in tensors.items()}
    args = (tensors["means"], tensors["quats"], tensors["scales"], tensors["opacities"], tensors["colors"], cams)
    kw = dict(features=tensors["features"], background=tensors["background"], **kwargs)
    return tensors, rasterize(*args, settings=settings, **kw), rasterize_reference(*args, **kw)


def assert_outputs_close(ours, ref, atol=1e-4):
    for name in OUTPUTS:
        a, b = getattr(ours, name), getattr(ref, name)
        if b is None:
            assert a is None
            continue
        assert a.shape == b.shape, name
        err = float((a.detach().cpu() - b.detach().cpu()).abs().max()) if b.numel() else 0.0
        assert err < atol, f"{name}: max abs error {err}"
    assert torch.equal(ours.radii.cpu(), ref.radii.cpu())


def relative_error(a, b):
    return float((a - b).norm() / b.norm().clamp_min(1e-12))


def raw_forward(scene, tiled):
    """Kernel outputs of one scene: rgb, depth, t_final, last and (if any) the padded features."""
    tensors, cams = scene
    width, height = cams.size
    inp = prepare_inputs(
        tensors["means"], tensors["quats"], tensors["scales"], tensors["opacities"], tensors["colors"], cams,
        features=tensors["features"], background=tensors["background"],
    )
    device = vista_device.resolve(inp.device)
    cam = renderer._camera(inp)
    with torch.no_grad():
        means2d, conics, depths, radii, counts = renderer._ProjectGaussians.apply(
            inp.means, inp.quats, inp.scales, cam, device
        )
        bins = bin_tiles(means2d, radii, depths, counts, cam, device)
        colors = inp.colors  # raw RGB scenes only: the colour stage is not under test here
        data = renderer._raster_data(
            means2d, conics, colors, inp.opacities, depths, inp.background, bins, width, height, cam.tiles_x
        )
        out = {
            "rgb": torch.empty(height, width, 3, device=device),
            "depth": torch.empty(height, width, device=device),
            "t_final": torch.empty(height, width, device=device),
            "last": torch.empty(height, width, dtype=torch.int32, device=device),
        }
        with renderer._stream(device):
            renderer._launch_forward(
                data, out["rgb"], out["depth"], out["t_final"], out["last"], bins.n_tiles, device, tiled=tiled
            )
            if inp.features is not None and inp.features.shape[1]:
                feats = inp.features
                if feats.shape[1] % renderer._CHUNK:
                    feats = torch.nn.functional.pad(feats, (0, renderer._CHUNK - feats.shape[1] % renderer._CHUNK))
                out["features"] = torch.empty(height, width, feats.shape[1], device=device)
                renderer._launch_features(data, feats, out["last"], out["features"], bins.n_tiles, device, tiled=tiled)
    return out, bins
