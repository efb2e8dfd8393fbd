"""Timing and reporting shared by the benchmark scripts.

Every benchmark prints a markdown table and, with --record, appends it to benchmarks/RESULTS.md
under a heading naming the benchmark, the device and the date. GPU work is timed with CUDA
events after a warm-up; figures are medians.
"""

from __future__ import annotations

import argparse
import datetime
import os
import pathlib
import pickle
import platform
import statistics
import time
from collections.abc import Callable

import torch
import warp as wp

# VISTA_BENCH_RESULTS redirects the record (e.g. on a remote GPU machine whose files come back later).
RESULTS = pathlib.Path(os.environ.get("VISTA_BENCH_RESULTS", pathlib.Path(__file__).resolve().parent / "RESULTS.md"))


def parser(description: str) -> argparse.ArgumentParser:
    """Argument parser with the options every benchmark takes."""
    args = argparse.ArgumentParser(description=description)
    args.add_argument("--device", default=None, help='"cpu" or "cuda:0" (default: vista.device.default())')
    args.add_argument("--repeats", type=int, default=10, help="timed repetitions (median reported)")
    args.add_argument("--warmup", type=int, default=2, help="untimed repetitions first")
    args.add_argument("--record", action="store_true", help="append the table to benchmarks/RESULTS.md")
    args.add_argument("--small", action="store_true", help="CPU-sized problems")
    args.add_argument("--memo", default=None, help="pickle file memoising CPU-side set-up (scene generation, pose pools)")
    return args


def memo(path: str | None, key: tuple, compute: Callable[[], object]):
    """`compute()`, memoised under `key` in the pickle file `path` (None: no memo).

    Scene generation and pose pools run Warp CPU kernels; a GPU machine whose Warp build has no
    CPU compiler can replay them from a file made on another machine with the same code.
    """
    if path is None:
        return compute()
    file = pathlib.Path(path)
    store = pickle.loads(file.read_bytes()) if file.exists() else {}
    if key not in store:
        store[key] = compute()
        file.write_bytes(pickle.dumps(store))
    return store[key]


def device_name(device: str) -> str:
    """Human-readable name of a Warp device, e.g. 'NVIDIA H100 80GB HBM3' or the CPU model."""
    if device.startswith("cuda"):
        return wp.get_device(device).name
    return platform.processor() or platform.machine() or "cpu"


def time_median(fn: Callable[[], object], device: str, repeats: int = 10, warmup: int = 2) -> float:
    """Median wall time of `fn()` in seconds: CUDA events on a GPU, perf_counter on the CPU."""
    for _ in range(warmup):
        fn()
    times = []
    is_cuda = device.startswith("cuda")
    for _ in range(repeats):
        if is_cuda:
            wp.synchronize_device(device)
            torch.cuda.synchronize()
            start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
            start.record()
            fn()
            wp.synchronize_device(device)
            end.record()
            torch.cuda.synchronize()
            times.append(start.elapsed_time(end) / 1000.0)
        else:
            begin = time.perf_counter()
            fn()
            wp.synchronize_device(device)
            times.append(time.perf_counter() - begin)
    return statistics.median(times)


def table(headers: list[str], rows: list[list]) -> str:
    """A markdown table; floats printed with 4 significant digits."""

    def cell(value) -> str:
        if isinstance(value, float):
            return f"{value:.4g}"
        return str(value)

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def report(title: str, device: str, text: str, record: bool, notes: str = "") -> None:
    """Print `text` (a table) and, when `record`, append it to RESULTS.md with device and date."""
    stamp = datetime.date.today().isoformat()
    block = f"### {title}\n\nDevice: {device_name(device)} ({device}); {stamp}. {notes}\n\n{text}\n"
    print(block)
    if record:
        with RESULTS.open("a") as out:
            out.write("\n" + block)
