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


_SCALARS = {torch.float32: wp.float32, torch.int32: wp.int32, torch.int64: wp.int64}

# Warp views by (data pointer, shape, dtype, device). A view is nothing but those four values, so
# a cached one is interchangeable with a new one; building a wp.array costs ~25 us of Python, and
# a training step makes ~50 of them, mostly for parameters (stable pointers) and for buffers that
# torch's caching allocator hands out at the same addresses step after step.
_VIEWS: dict = {}
_VIEWS_MAX = 4096


def warp_view(tensor: torch.Tensor, dtype=None) -> wp.array:
    """Zero-copy Warp view of a contiguous tensor (no Warp-side gradient buffer); a vector or
    matrix `dtype` takes the last axes (default: the tensor's scalar type).

    Built from the data pointer (about 2x cheaper than wp.from_torch) and cached (above). The view
    does not own the memory: callers keep the tensor referenced until the launch is enqueued, and
    since the kernels run on torch's current stream (`torch_stream`), memory that torch frees
    afterwards is reused only by work ordered after them.
    """
    if not tensor.is_contiguous():
        raise ValueError("internal: Warp views need contiguous tensors")
    if dtype is None:
        dtype = _SCALARS[tensor.dtype]
    inner = getattr(dtype, "_shape_", ())
    shape = tuple(tensor.shape[: tensor.ndim - len(inner)])
    key = (tensor.data_ptr(), shape, dtype, tensor.device)
    view = _VIEWS.get(key)
    if view is None:
        if len(_VIEWS) >= _VIEWS_MAX:
            _VIEWS.clear()
        view = _VIEWS[key] = wp.array(ptr=key[0], dtype=dtype, shape=shape, device=warp_device(tensor.device))
    return view


@functools.cache
def warp_device(device: torch.device):
    """The Warp device of a torch device."""
    return wp.get_device("cpu" if device.type == "cpu" else f"cuda:{device.index or 0}")
