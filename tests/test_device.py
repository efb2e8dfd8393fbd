import pytest
import torch

from tests.helpers import all_devices
from vista import device as vista_device
from vista.checks import as_tensor


def test_default_is_cpu_or_cuda():
    expected = "cuda:0" if "cuda:0" in vista_device.available() else "cpu"
    assert vista_device.default() == expected


def test_resolve_rejects_unknown_device():
    with pytest.raises(ValueError, match="device="):
        vista_device.resolve("tpu:3")


@all_devices
def test_as_tensor_moves_and_checks(device):
    tensor = as_tensor([[1.0, 2.0, 3.0]], "xyz", (None, 3), device=device)
    assert tensor.device == torch.device(device)
    with pytest.raises(ValueError, match=r"xyz: expected shape \[\*, 3\]"):
        as_tensor([[1.0, 2.0]], "xyz", (None, 3))
    with pytest.raises(ValueError, match="pose: contains NaN"):
        as_tensor([float("nan")], "pose", (1,))
