"""Device selection shared by every stage.

Warp and torch name devices the same way ("cpu", "cuda:0"), so one string serves both.
"""

from __future__ import annotations

import contextlib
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


# Warp views of torch streams by (device, stream handle). A new wp.Stream per launch block would
# also mean a new CUDA event for the sync on entry (Stream caches its event per object).
_TORCH_STREAMS: dict = {}


def torch_stream(device: str):
    """Context in which Warp launches on `device` go to torch's current CUDA stream (CPU: no-op).

    Kernels that read torch tensors then run in order with the torch work that made them, with
    no host sync. Entering makes that stream wait for Warp's previous current stream (work that
    Warp queued there may have produced the inputs); nested entries on the same stream cost
    nothing.
    """
    if not device.startswith("cuda"):
        return contextlib.nullcontext()
    current = torch.cuda.current_stream(device)
    key = (device, current.cuda_stream)
    stream = _TORCH_STREAMS.get(key)
    if stream is None:
        stream = _TORCH_STREAMS[key] = wp.stream_from_torch(current)
    if wp.get_device(device).stream is stream:
        return contextlib.nullcontext()
    return wp.ScopedStream(stream)
