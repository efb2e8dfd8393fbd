"""VISTA-Map / VISTA-Score throughput: integrate_cameras, image_gains, trajectory_scores.

Scene: a room filling the grid (floor, ceiling at 3 m, four walls, 24 random boxes) sampled as a
point cloud of about 8 points per surface voxel; training and candidate cameras stand inside the
room at 1 to 2 m height looking at random points. Sizes (GPU defaults):
- integrate_cameras of 30 frames at 640x480 (9.2 M rays) on 128^3 and 256^3 grids (0.05 m and
  0.025 m voxels over the same 6.4 m room): rays/s and voxel steps/s;
- image_gains of 20,000 candidate cameras at 64x48 on the 128^3 grid: candidates/s;
- trajectory_scores of 2,000 trajectories x 10 waypoints at 64x48 on the 128^3 grid;
- the batch-aware gain (vista/score/pending.py): image_gains of the 20,000 candidates with 3
  pending views, and one pick added to fresh PendingViews (slot grid, first hits, bits);
- unobserved_coverage of 20 test views at 320x240 by 4 picks at 64x48 (the study's per-round record);
- the VISTA authors' own check (their torch code on an H100: integrate 0.70 s, render 0.30 s): an object (a unit sphere of points) in a 100^3 grid over its box, 100 training and
  100 candidate cameras at 200x200 (f = 100) around it.
--small: 64^3 grid, 4 frames at 160x120, 64 candidates, 16 x 4 trajectories; authors' check at
32^3 with 10 cameras at 64x64 (CPU).

    python -m benchmarks.bench_voxel --device cuda:0 --record
    python -m benchmarks.bench_voxel --device cpu --small --record
"""

from __future__ import annotations

import numpy as np
import torch

from benchmarks.common import parser, report, table, time_median
from vista import device as vista_device
from vista.cameras import Cameras
from vista.geometry import look_at
from vista.map.coverage import unobserved_coverage
from vista.map.voxel_map import VoxelMap
from vista.score.gain import image_gains, render_gains, trajectory_scores
from vista.score.pending import PendingViews

ROOM = 6.4  # m, side of the cubic grid


def room_points(voxel: float, rng: np.random.Generator) -> np.ndarray:
    """Points on the room's surfaces, about 8 per voxel of surface."""
    density = 8.0 / voxel**2
    lo, hi, ceiling = 0.1, ROOM - 0.1, 3.0
    quads = [  # (origin, edge u, edge v)
        ((lo, lo, lo), (hi - lo, 0, 0), (0, hi - lo, 0)),
        ((lo, lo, ceiling), (hi - lo, 0, 0), (0, hi - lo, 0)),
        ((lo, lo, lo), (hi - lo, 0, 0), (0, 0, ceiling - lo)),
        ((lo, hi, lo), (hi - lo, 0, 0), (0, 0, ceiling - lo)),
        ((lo, lo, lo), (0, hi - lo, 0), (0, 0, ceiling - lo)),
        ((hi, lo, lo), (0, hi - lo, 0), (0, 0, ceiling - lo)),
    ]
    for _ in range(24):  # box faces (top and four sides)
        c = rng.uniform([0.8, 0.8, 0.0], [ROOM - 0.8, ROOM - 0.8, 0.0])
        s = rng.uniform([0.2, 0.2, 0.3], [0.8, 0.8, 1.5])
        x0, y0 = c[0] - s[0] / 2, c[1] - s[1] / 2
        quads += [
            ((x0, y0, s[2]), (s[0], 0, 0), (0, s[1], 0)),
            ((x0, y0, lo), (s[0], 0, 0), (0, 0, s[2])),
            ((x0, y0 + s[1], lo), (s[0], 0, 0), (0, 0, s[2])),
            ((x0, y0, lo), (0, s[1], 0), (0, 0, s[2])),
            ((x0 + s[0], y0, lo), (0, s[1], 0), (0, 0, s[2])),
        ]
    out = []
    for origin, u, v in quads:
        o, u, v = map(np.asarray, (origin, u, v))
        n = int(np.linalg.norm(u) * np.linalg.norm(v) * density) + 1
        a, b = rng.random((2, n, 1))
        out.append(o + a * u + b * v)
    return np.concatenate(out).astype(np.float32)


def cameras(n: int, rng: np.random.Generator) -> torch.Tensor:
    eyes = rng.uniform([1.0, 1.0, 1.0], [ROOM - 1.0, ROOM - 1.0, 2.0], size=(n, 3))
    targets = rng.uniform([0.5, 0.5, 0.3], [ROOM - 0.5, ROOM - 0.5, 2.5], size=(n, 3))
    return look_at(eyes, targets)


def intrinsics(width: int, height: int) -> np.ndarray:
    f = 0.5 * width / np.tan(np.radians(45.0))  # 90 deg horizontal field of view
    return np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])


def authors_check(device: str, args, rng: np.random.Generator) -> list[list]:
    """The sizes of the authors' bunny check, on a sphere of points instead of the bunny."""
    n, cams, size = (32, 10, 64) if args.small else (100, 100, 200)
    points = rng.normal(size=(200_000 if not args.small else 20_000, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    vmap = VoxelMap([-1.0] * 3, [1.0] * 3, 2.0 / n, device=device)
    vmap.integrate_points(torch.as_tensor(points, dtype=torch.float32, device=device))
    points_only = vmap._classes.clone()

    def ring(count):
        d = rng.normal(size=(count, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return look_at(2.5 * d, np.zeros((count, 3)), up=(0.3, 0.2, 0.93)).to(device)

    K = np.array([[100.0 * size / 200, 0, size / 2], [0, 100.0 * size / 200, size / 2], [0, 0, 1]])
    train, cands = Cameras(K, ring(cams), size, size), Cameras(K, ring(cams), size, size)

    def integrate():
        vmap._classes.copy_(points_only)
        vmap._masks.zero_()
        vmap.integrate_cameras(train)

    t_int = time_median(integrate, device, args.repeats, args.warmup)
    t_ren = time_median(lambda: render_gains(vmap, cands), device, args.repeats, args.warmup)
    rays = cams * size * size
    return [
        [f"authors' check: integrate {cams} x {size}x{size}", f"{n}^3", t_int * 1e3, rays / t_int, "-",
         "theirs (H100): 700 ms at 100 x 200x200"],
        [f"authors' check: render {cams} x {size}x{size}", f"{n}^3", t_ren * 1e3, rays / t_ren, "-",
         "theirs (H100): 300 ms at 100 x 200x200"],
    ]


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    device = vista_device.resolve(args.device)
    rng = np.random.default_rng(0)
    if args.small:
        grids, frames, (fw, fh), n_cand, (n_traj, n_way) = [64], 4, (160, 120), 64, (16, 4)
    else:
        grids, frames, (fw, fh), n_cand, (n_traj, n_way) = [128, 256], 30, (640, 480), 20000, (2000, 10)
    cw, ch = 64, 48
    rows = []
    K, Kc = intrinsics(fw, fh), intrinsics(cw, ch)
    train = Cameras(K, cameras(frames, rng).to(device), fw, fh)
    cands = Cameras(Kc, cameras(n_cand, rng).to(device), cw, ch)
    traj = Cameras(Kc, cameras(n_traj * n_way, rng).to(device), cw, ch)  # n_traj trajectories of n_way
    for n in grids:
        voxel = ROOM / n
        vmap = VoxelMap([0, 0, 0], [ROOM] * 3, voxel, device=device, capacity=1 << 16)
        vmap.integrate_points(torch.as_tensor(room_points(voxel, rng), device=device))
        points_only = vmap._classes.clone()

        def integrate():
            vmap._classes.copy_(points_only)  # start each repetition from an uncarved grid
            vmap._masks.zero_()
            vmap.integrate_cameras(train)

        seconds = time_median(integrate, device, args.repeats, args.warmup)
        vmap._classes.copy_(points_only)
        vmap._masks.zero_()
        steps = int(vmap.integrate_cameras(train, return_steps=True).sum())
        rays = frames * fw * fh
        rows.append([f"integrate_cameras {frames} x {fw}x{fh}", f"{n}^3", seconds * 1e3, rays / seconds,
                     steps / seconds, f"{steps / rays:.1f} steps/ray"])
        if n == grids[0]:
            seconds = time_median(lambda: image_gains(vmap, cands), device, args.repeats, args.warmup)
            rows.append([f"image_gains {n_cand} x {cw}x{ch}", f"{n}^3", seconds * 1e3, n_cand * cw * ch / seconds,
                         "-", f"{n_cand / seconds:.4g} candidates/s"])
            seconds = time_median(lambda: render_gains(vmap, cands), device, args.repeats, args.warmup)
            rows.append([f"render {n_cand} x {cw}x{ch}", f"{n}^3", seconds * 1e3, n_cand * cw * ch / seconds,
                         "-", f"{n_cand / seconds:.4g} candidates/s"])
            seconds = time_median(lambda: trajectory_scores(vmap, traj, n_way, c=1.0, gamma=0.9), device,
                                  args.repeats, args.warmup)
            rows.append([f"trajectory_scores {n_traj} x {n_way} x {cw}x{ch}", f"{n}^3", seconds * 1e3,
                         n_traj * n_way * cw * ch / seconds, "-",
                         f"{n_traj * n_way / seconds:.4g} cameras/s"])
            pending = PendingViews(vmap)
            pending.add(cands[:3])
            seconds = time_median(lambda: image_gains(vmap, cands, pending=pending), device, args.repeats,
                                  args.warmup)
            rows.append([f"image_gains {n_cand} x {cw}x{ch}, 3 pending views", f"{n}^3", seconds * 1e3,
                         n_cand * cw * ch / seconds, "-", f"{n_cand / seconds:.4g} candidates/s"])
            seconds = time_median(lambda: PendingViews(vmap).add(cands[:1]), device, args.repeats,
                                  args.warmup)
            rows.append([f"PendingViews + add 1 x {cw}x{ch}", f"{n}^3", seconds * 1e3, cw * ch / seconds, "-",
                         "one batch-aware pick"])
            tw, th = (80, 60) if args.small else (320, 240)
            test = Cameras(torch.as_tensor(intrinsics(tw, th), dtype=torch.float32), cameras(20, rng).to(device), tw, th)
            picks = cands[:4]
            seconds = time_median(lambda: unobserved_coverage(vmap, test, picks), device, args.repeats, args.warmup)
            rows.append([f"unobserved_coverage 20 x {tw}x{th} + 4 picks", f"{n}^3", seconds * 1e3,
                         (20 * tw * th + 4 * cw * ch) / seconds, "-", "per-round record of the study"])
    rows += authors_check(device, args, rng)
    text = table(["operation", "grid", "ms", "rays/s", "voxel steps/s", "note"], rows)
    report("bench_voxel: VISTA-Map integration and VISTA-Score", device, text, args.record,
           notes="Room scene, cameras inside it; targets on an H100: integrate 30 x 640x480 < 50 ms, "
                 ">= 20,000 candidates/s at 64x48 on 128^3.")


if __name__ == "__main__":
    main()
