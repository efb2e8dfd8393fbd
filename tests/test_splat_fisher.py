"""FisherRF diagonal (vista.splat.renderer.fisher_diagonal) against autograd over pixels of the twin."""

from __future__ import annotations

import pytest
import torch

from tests.helpers import all_devices
from vista.cameras import Cameras
from vista.splat.reference import fisher_diagonal_reference
from vista.splat.renderer import fisher_diagonal


def tiny_scene(sh_degree=None, n=20, seed=1, device="cpu"):
    gen = torch.Generator().manual_seed(seed)
    means = torch.randn(n, 3, generator=gen) * torch.tensor([0.9, 0.7, 0.4]) + torch.tensor([0.0, 0.0, 4.0])
    quats = torch.randn(n, 4, generator=gen)
    scales = torch.rand(n, 3, generator=gen) * 0.3 + 0.1
    opacities = torch.rand(n, generator=gen) * 0.9 + 0.05
    if sh_degree is None:
        colors = torch.rand(n, 3, generator=gen)
    else:
        colors = torch.randn(n, (sh_degree + 1) ** 2, 3, generator=gen) * 0.3
    K = torch.tensor([[12.0, 0.0, 6.0], [0.0, 12.0, 5.0], [0.0, 0.0, 1.0]])
    args = [t.to(device) for t in (means, quats, scales, opacities, colors)]
    return args + [Cameras(K.to(device), torch.eye(4, device=device), 12, 10)]


@all_devices
@pytest.mark.parametrize("sh_degree", [None, 2])
@pytest.mark.parametrize("wrt", ["inputs", "training"])
@pytest.mark.parametrize("cpu_lanes", [1, 32])
def test_fisher_matches_autograd_over_pixels(device, sh_degree, wrt, cpu_lanes, monkeypatch):
    """cpu_lanes=32 runs the 32-lane block sums with Warp's cooperative CPU fibers (as on a GPU)."""
    import warp as wp

    if cpu_lanes > 1:
        if device != "cpu":
            pytest.skip("CPU fibers only")
        monkeypatch.setattr(wp.config, "enable_cpu_blocks", True)
    args = tiny_scene(sh_degree=sh_degree, device=device)
    background = torch.tensor([0.3, 0.6, 0.1], device=device)
    ours = fisher_diagonal(*args, background=background, wrt=wrt)
    ref = fisher_diagonal_reference(*args, background=background, wrt=wrt)
    color_key = "colors" if sh_degree is None else "sh"
    assert set(ours) == {"means", "quats", "scales", "opacities", color_key}
    for name, expected in ref.items():
        got = ours[name]
        assert got.shape == expected.shape, name
        scale = float(expected.abs().max())
        assert scale > 0, name
        err = float((got - expected).abs().max()) / scale
        assert err < 1e-4, f"{name}: error {err} relative to max {scale}"


@all_devices
def test_fisher_is_not_the_square_of_the_summed_gradient(device):
    """Squares are per pixel: the result must differ from (sum_p grad)^2, and is >= 0."""
    from vista.splat.renderer import rasterize

    args = tiny_scene(device=device)
    ours = fisher_diagonal(*args)
    means = args[0].clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(rasterize(means, *args[1:]).rgb.sum(), [means])
    assert float(ours["means"].min()) >= 0
    assert float((ours["means"] - grad * grad).abs().max()) > 1e-3 * float(ours["means"].max())


@all_devices
def test_fisher_empty_model_and_bad_wrt(device):
    args = tiny_scene(n=0, device=device)
    out = fisher_diagonal(*args)
    assert out["means"].shape == (0, 3) and out["colors"].shape == (0, 3)
    with pytest.raises(ValueError, match="wrt"):
        fisher_diagonal(*tiny_scene(device=device), wrt="logits")
