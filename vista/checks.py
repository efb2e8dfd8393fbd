"""Validation and conversion at public boundaries.

Public functions accept numpy arrays or torch tensors (CPU or CUDA) and return torch tensors
on the object's device. These helpers turn an input into a float32 (or given dtype) contiguous
tensor on the target device and raise a ValueError that names the argument and what was
expected: wrong rank or size, NaN or infinite values.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch


def as_tensor(
    value,
    name: str,
    shape: Sequence[int | None] | None = None,
    *,
    device: str | torch.device = "cpu",
    dtype: torch.dtype = torch.float32,
    finite: bool = True,
) -> torch.Tensor:
    """Convert `value` to a contiguous tensor on `device` and check it.

    Args:
        value: numpy array, torch tensor, or nested sequence.
        name: the argument's name, used in error messages.
        shape: expected shape; None entries match any size, a leading Ellipsis (...) is not
            supported: give the full rank.
        finite: reject NaN / inf (floating dtypes only).
    """
    if value is None:
        raise ValueError(f"{name}: expected an array, got None")
    if isinstance(value, torch.Tensor):
        tensor = value.detach() if not value.requires_grad else value
        tensor = tensor.to(device=device, dtype=dtype)
    else:
        try:
            array = np.asarray(value)
        except Exception as error:  # ragged lists and the like
            raise ValueError(f"{name}: expected an array, got {type(value).__name__}") from error
        if array.dtype == object:
            raise ValueError(f"{name}: expected a numeric array, got dtype=object")
        tensor = torch.as_tensor(array).to(device=device, dtype=dtype)
    if shape is not None:
        check_shape(tensor, name, shape)
    if finite and tensor.is_floating_point() and tensor.numel() and not bool(torch.isfinite(tensor).all()):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return tensor.contiguous()


def check_shape(tensor, name: str, shape: Sequence[int | None]) -> None:
    """Raise ValueError unless `tensor.shape` matches `shape` (None = any size)."""
    actual = tuple(tensor.shape)
    expected = tuple(shape)
    ok = len(actual) == len(expected) and all(e is None or a == e for a, e in zip(actual, expected))
    if not ok:
        pretty = "[" + ", ".join("*" if e is None else str(e) for e in expected) + "]"
        raise ValueError(f"{name}: expected shape {pretty}, got {list(actual)}")


def check_positive(value: float, name: str) -> None:
    """Raise ValueError unless `value` is a finite number > 0."""
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name}: expected a positive finite number, got {value!r}")


def require_positive(obj, *names: str) -> None:
    """Raise ValueError unless each named attribute of `obj` (a config) is a finite number > 0."""
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name}: expected a positive number, got {value!r}")


def require_non_negative(obj, *names: str) -> None:
    """Raise ValueError unless each named attribute of `obj` is a finite number >= 0."""
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")


def require_ints(obj, minimum: int, *names: str) -> None:
    """Raise ValueError unless each named attribute of `obj` is an int >= minimum."""
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise ValueError(f"{name}: expected an int >= {minimum}, got {value!r}")

