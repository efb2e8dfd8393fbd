"""Device selection shared by every stage.

Warp and torch name devices the same way ("cpu", "cuda:0"), so one string serves both.
"""

from __future__ import annotations

import functools

import torch
import warp as wp


@functools.cache
def _init() -> None:
    wp.config.quiet = True
    wp.init()


def default() -> str:
    """"cuda:0" when Warp sees a GPU, else "cpu"."""
    _init()
    return "cuda:0" if wp.is_cuda_available() else "cpu"


def available() -> list[str]:
    """Every device the tests should run on: "cpu" always, "cuda:0" when present."""
    _init()
    return ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])


def resolve(device: str | torch.device | None) -> str:
    """Normalise a device argument (None means `default()`) to a Warp/torch device string.

    Raises ValueError for a device that Warp cannot use (e.g. "cuda:0" on a CPU-only machine).
    """
    _init()
    if device is None:
        return default()
    name = str(device)
    if name == "cuda":
        name = "cuda:0"
    if name not in available():
        raise ValueError(f"device={device!r}: expected one of {available()}")
    return name
