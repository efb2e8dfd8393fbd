"""LPIPS (AlexNet) in plain torch: against an nn.Module twin, identities and load errors."""

from __future__ import annotations

import pytest
import torch

from tests.helpers import all_devices
from vista.metrics.lpips import CHANNELS, LPIPS, LPIPSWeights, load_lpips, lpips


def _twin(state: dict, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Independent LPIPS: torch.nn layers loaded by load_state_dict, channel-first inputs."""
    features = torch.nn.Sequential(
        torch.nn.Conv2d(3, 64, 11, 4, 2), torch.nn.ReLU(), torch.nn.MaxPool2d(3, 2),
        torch.nn.Conv2d(64, 192, 5, 1, 2), torch.nn.ReLU(), torch.nn.MaxPool2d(3, 2),
        torch.nn.Conv2d(192, 384, 3, 1, 1), torch.nn.ReLU(),
        torch.nn.Conv2d(384, 256, 3, 1, 1), torch.nn.ReLU(),
        torch.nn.Conv2d(256, 256, 3, 1, 1), torch.nn.ReLU(),
    )
    features.load_state_dict({k[len("features."):]: v for k, v in state.items() if k.startswith("features.")})
    shift = torch.tensor([-0.030, -0.088, -0.188]).view(1, 3, 1, 1)
    scale = torch.tensor([0.458, 0.448, 0.450]).view(1, 3, 1, 1)
    taps = {1, 4, 7, 9, 11}

    def run(z):
        z = ((z * 2 - 1) - shift) / scale
        out = []
        for i, layer in enumerate(features):
            z = layer(z)
            if i in taps:
                out.append(z)
        return out

    total = 0.0
    with torch.no_grad():
        for layer, (fa, fb) in enumerate(zip(run(x), run(y))):
            na = fa / (torch.linalg.vector_norm(fa, dim=1, keepdim=True) + 1e-10)
            nb = fb / (torch.linalg.vector_norm(fb, dim=1, keepdim=True) + 1e-10)
            lin = torch.nn.functional.conv2d((na - nb) ** 2, state[f"lin{layer}.model.1.weight"])
            total = total + lin.mean(dim=(1, 2, 3))
    return total


@pytest.fixture
def weight_files(tmp_path):
    state = LPIPSWeights.random(seed=1).state_dict()
    backbone = {k: v for k, v in state.items() if k.startswith("features.")}
    heads = {k: v for k, v in state.items() if k.startswith("lin")}
    torch.save(backbone, tmp_path / "alexnet.pth")
    torch.save(heads, tmp_path / "alex_heads.pth")
    torch.save({f"net.{k}": v for k, v in state.items()}, tmp_path / "merged.pth")
    return tmp_path, state


@all_devices
def test_lpips_matches_nn_module_twin(weight_files, device):
    folder, state = weight_files
    model = LPIPS.from_files(folder / "alexnet.pth", folder / "alex_heads.pth", device=device)
    gen = torch.Generator().manual_seed(0)
    a = torch.rand(2, 40, 48, 3, generator=gen)
    b = (a + 0.2 * torch.randn(2, 40, 48, 3, generator=gen)).clamp(0, 1)
    value = model(a, b).cpu()
    assert value.shape == (2,)
    expected = _twin(state, a.permute(0, 3, 1, 2), b.permute(0, 3, 1, 2))
    # cuDNN may run the convolutions in TF32 on a GPU: a looser tolerance there.
    rtol = 1e-4 if device == "cpu" else 5e-3
    torch.testing.assert_close(value, expected, rtol=rtol, atol=1e-6)
    assert bool((value > 0).all())
    # Channel-first input and a single [H, W, 3] image give the same numbers.
    torch.testing.assert_close(model(a.permute(0, 3, 1, 2), b.permute(0, 3, 1, 2)).cpu(), value)
    single = model(a[0].numpy(), b[0].numpy()).cpu()
    assert single.dim() == 0
    torch.testing.assert_close(single, value[0], rtol=max(rtol, 1e-5), atol=1e-7)
    # One merged file (with a `net.` prefix) loads the same network.
    merged = LPIPS.from_files(folder / "merged.pth", device=device)
    torch.testing.assert_close(merged(a, b).cpu(), value)


def test_lpips_identical_images_is_zero_and_symmetric(weight_files):
    folder, _ = weight_files
    model = LPIPS.from_files(folder / "merged.pth", device="cpu")
    a = torch.rand(1, 33, 35, 3, generator=torch.Generator().manual_seed(4))
    b = torch.rand(1, 33, 35, 3, generator=torch.Generator().manual_seed(5))
    assert float(model(a, a)) == 0.0
    torch.testing.assert_close(model(a, b), model(b, a))


def test_lpips_without_weights_gives_none_and_reason(tmp_path):
    value, reason = lpips(torch.zeros(32, 32, 3), torch.zeros(32, 32, 3), backbone=None)
    assert value is None and "not configured" in reason
    model, reason = load_lpips(str(tmp_path / "absent.pth"))
    assert model is None and "absent.pth" in reason and "does not exist" in reason


def test_lpips_load_and_input_errors(weight_files, tmp_path):
    folder, state = weight_files
    with pytest.raises(FileNotFoundError, match="absent.pth"):
        LPIPS.from_files(tmp_path / "absent.pth")
    with pytest.raises(ValueError, match="missing weight 'lin0"):
        LPIPS.from_files(folder / "alexnet.pth", device="cpu")  # backbone without heads
    bad = dict(state)
    bad["lin2.model.1.weight"] = torch.zeros(1, CHANNELS[2] + 1, 1, 1)
    torch.save(bad, tmp_path / "bad.pth")
    with pytest.raises(ValueError, match="lin2.model.1.weight.*expected \\[1, 384, 1, 1\\]"):
        LPIPS.from_files(tmp_path / "bad.pth", device="cpu")
    (tmp_path / "junk.pth").write_text("not a checkpoint")
    with pytest.raises(ValueError, match="not a torch state dict"):
        LPIPS.from_files(tmp_path / "junk.pth")
    model = LPIPS.from_files(folder / "merged.pth", device="cpu")
    with pytest.raises(ValueError, match="at least 31x31"):
        model(torch.zeros(20, 40, 3), torch.zeros(20, 40, 3))
    with pytest.raises(ValueError, match="target: expected the shape of pred"):
        model(torch.zeros(32, 40, 3), torch.zeros(40, 32, 3))
    with pytest.raises(ValueError, match="pred: expected 3 colour channels"):
        model(torch.zeros(1, 4, 32, 40), torch.zeros(1, 4, 32, 40))
