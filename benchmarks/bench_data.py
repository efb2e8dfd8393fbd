"""Dataset I/O: load_dataset (decode + undistort + downscale) and save_nerfstudio throughput.

GPU run: `python -m benchmarks.bench_data --device cuda:0 --record` (full-resolution fox and
lego from ../shared/data, 640x480 RGB-D-label captures). CPU: add --small.
"""

from __future__ import annotations

import pathlib
import tempfile
import time

import numpy as np
import torch

from benchmarks.common import parser, report, table
from vista import device as vista_device
from vista.data import PosedFrame, load_dataset, save_nerfstudio
from vista.geometry import look_at

SHARED = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data"


def _capture(count: int, height: int, width: int) -> list[PosedFrame]:
    rng = np.random.default_rng(0)
    eyes = rng.uniform(-3, 3, (count, 3))
    poses = look_at(torch.tensor(eyes), torch.tensor(eyes + rng.normal(size=(count, 3)))).float()
    K = torch.tensor([[0.8 * width, 0, width / 2], [0, 0.8 * width, height / 2], [0, 0, 1.0]])
    return [
        PosedFrame(
            rgb=torch.rand(height, width, 3), K=K, c2w=poses[i], depth=torch.rand(height, width) * 8,
            labels=torch.randint(0, 30, (height, width), dtype=torch.int32), timestamp=0.1 * i,
        )
        for i in range(count)
    ]


def _median_wall(fn, repeats: int, warmup: int) -> float:
    # Loading is host work (file decoding) with device resampling inside; wall time is what a user waits.
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        if torch.cuda.is_available():
            torch.cuda.synchronize()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    device = vista_device.resolve(args.device)
    repeats, warmup = (1, 0) if args.small else (max(1, args.repeats // 5), 1)
    rows = []
    loads = [("fox", "all", 8 if args.small else 1), ("fox", "all", 4 if args.small else 2),
             ("lego", "train", 8 if args.small else 1)]
    for name, split, downscale in loads:
        if not (SHARED / name).exists():
            print(f"skipping {name}: {SHARED / name} is absent")
            continue
        frames = load_dataset(SHARED / name, split=split, downscale=downscale, device=device)
        seconds = _median_wall(
            lambda: load_dataset(SHARED / name, split=split, downscale=downscale, device=device), repeats, warmup
        )
        size = f"{frames[0].width}x{frames[0].height}"
        rows.append([f"load_dataset {name} {split} /{downscale}", len(frames), size, seconds, len(frames) / seconds])
    count, height, width = (8, 120, 160) if args.small else (100, 480, 640)
    capture = _capture(count, height, width)
    with tempfile.TemporaryDirectory() as folder:
        seconds = _median_wall(lambda: save_nerfstudio(capture, folder), repeats, warmup)
        rows.append(["save_nerfstudio rgb+depth+labels", count, f"{width}x{height}", seconds, count / seconds])
        seconds = _median_wall(lambda: load_dataset(folder, split="all", device=device), repeats, warmup)
        rows.append(["load_dataset capture (no distortion)", count, f"{width}x{height}", seconds, count / seconds])
    text = table(["operation", "frames", "output size", "seconds (median)", "frames / s"], rows)
    report("bench_data: dataset I/O", device, text, args.record, notes="Wall time incl. PNG/JPEG decoding.")


if __name__ == "__main__":
    main()
