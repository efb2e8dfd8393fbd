"""VISTA-Plan: one full replan (flatten, frontiers, semantic samples, Dijkstra, GMM, trajectory
sampling, headings, batched scoring) and each step's share of it.

Map: a 12.8 x 12.8 x 3.2 m floor of four rooms (outer walls, a cross of interior walls with
one doorway each, 24 boxes, a ceiling at 2.8 m) sampled as points, carved by 16 training
cameras (160x120) at 1 m height in the first room; one box is the relevant object. The robot
stands in the first room. Default sizes (GPU): 0.1 m voxels (128 x 128 x 32), 256 trajectories
x 8 waypoints scored at 64x48 rays (configs/plan/vista.yaml). --small (CPU): 0.2 m voxels
(64 x 64 x 16), 64 trajectories x 8 waypoints at 32x24.

    python -m benchmarks.bench_plan --device cuda:0 --record
    python -m benchmarks.bench_plan --device cpu --small --torch-threads 1 --record

Target on an H100: <= 20 ms per replan. Duplicate paths (targets whose paths agree over the
horizon) are collapsed before scoring, so a replan scores fewer than 256 trajectories; the last
row times the score of a full batch of 256 x 8 alone.
"""

from __future__ import annotations

import os
import statistics

import numpy as np
import torch

from benchmarks.common import parser, report, table, time_median
from vista import device as vista_device
from vista.cameras import Cameras
from vista.geometry import intrinsics_from_fov, pose6_to_c2w
from vista.config import to_config
from vista.map.voxel_map import VoxelMap
from vista.plan import PlannerInput, VistaPlanner, VistaPlannerConfig
from vista.score.gain import trajectory_scores
from vista.sim.robot import RobotModel

SIDE, HEIGHT, CEILING = 12.8, 3.2, 2.8
STEPS = ("flatten", "frontiers", "semantic_samples", "dijkstra", "gmm", "sample_trajectories", "headings", "score",
         "select")


def _quad(origin, u, v, density, rng):
    o, u, v = (np.asarray(x, dtype=np.float64) for x in (origin, u, v))
    n = int(np.linalg.norm(u) * np.linalg.norm(v) * density) + 1
    a, b = rng.random((2, n, 1))
    return o + a * u + b * v


def floor_points(voxel: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(points [M, 3], box of the relevant object (lower [3], upper [3]))."""
    density = 6.0 / voxel**2
    lo, hi, mid, door = 0.15, SIDE - 0.15, SIDE / 2, 1.2
    quads = [((lo, lo, 0.02), (hi - lo, 0, 0), (0, hi - lo, 0)), ((lo, lo, CEILING), (hi - lo, 0, 0), (0, hi - lo, 0))]
    for fixed in (lo, hi):
        quads += [((lo, fixed, 0), (hi - lo, 0, 0), (0, 0, CEILING)), ((fixed, lo, 0), (0, hi - lo, 0), (0, 0, CEILING))]
    # Interior cross: each of its four arms has a doorway in the middle.
    for start, end in ((lo, mid), (mid, hi)):
        gap0, gap1 = (start + end - door) / 2, (start + end + door) / 2
        for a, b in ((start, gap0), (gap1, end)):
            quads += [((a, mid, 0), (b - a, 0, 0), (0, 0, CEILING)), ((mid, a, 0), (0, b - a, 0), (0, 0, CEILING))]
    boxes = []
    for _ in range(24):
        c = rng.uniform(0.8, SIDE - 0.8, 2)
        s = rng.uniform([0.3, 0.3, 0.4], [0.9, 0.9, 1.4])
        x0, y0 = c - s[:2] / 2
        boxes.append((np.array([x0, y0, 0.0]), np.array([x0 + s[0], y0 + s[1], s[2]])))
        quads += [((x0, y0, s[2]), (s[0], 0, 0), (0, s[1], 0)), ((x0, y0, 0), (s[0], 0, 0), (0, 0, s[2])),
                  ((x0, y0 + s[1], 0), (s[0], 0, 0), (0, 0, s[2])), ((x0, y0, 0), (0, s[1], 0), (0, 0, s[2])),
                  ((x0 + s[0], y0, 0), (0, s[1], 0), (0, 0, s[2]))]
    points = np.concatenate([_quad(o, u, v, density, rng) for o, u, v in quads]).astype(np.float32)
    return points, boxes[0]


def build_map(voxel: float, device: str, rng: np.random.Generator) -> tuple[VoxelMap, RobotModel, np.ndarray]:
    points, (box_lo, box_hi) = floor_points(voxel, rng)
    vmap = VoxelMap([0.0, 0.0, 0.0], [SIDE, SIDE, HEIGHT], voxel, device=device, capacity=1 << 17)
    vmap.integrate_points(torch.as_tensor(points, device=device))
    robot = RobotModel(max_speed=0.5, max_yaw_rate=1.0, radius=0.25, camera_height=1.0)
    xy = rng.uniform(1.0, SIDE / 2 - 1.0, (16, 2))
    states = torch.as_tensor(np.concatenate([xy, rng.uniform(-np.pi, np.pi, (16, 1))], 1), dtype=torch.float32)
    K = intrinsics_from_fov(70.0, 160, 120)
    vmap.integrate_cameras(Cameras(K, robot.camera_c2w(states).to(device), 160, 120))
    centres = vmap.voxel_centers()
    lo = torch.as_tensor(box_lo, dtype=torch.float32, device=device) - voxel
    hi = torch.as_tensor(box_hi, dtype=torch.float32, device=device) + voxel
    vmap.set_relevance(((centres > lo) & (centres < hi)).all(1).float())
    start = np.array([xy[0, 0], xy[0, 1], 0.0])
    return vmap, robot, start


def main() -> None:
    options = parser(__doc__.splitlines()[0])
    options.add_argument("--torch-threads", type=int, default=None,
                         help="torch intra-op threads (on a busy CPU, 1 avoids OpenMP waits on tiny tensors)")
    args = options.parse_args()
    if args.torch_threads is not None:
        torch.set_num_threads(args.torch_threads)
    device = vista_device.resolve(args.device)
    rng = np.random.default_rng(0)
    if args.small:
        voxel, count, (width, height) = 0.2, 64, (32, 24)
    else:
        voxel, count, (width, height) = 0.1, 256, (64, 48)
    vmap, robot, start = build_map(voxel, device, rng)
    config = to_config(VistaPlannerConfig, {"trajectories": {"count": count, "waypoints": 8},
                                           "score": {"width": width, "height": height}})
    planner = VistaPlanner(config)
    plans = []

    def replan():
        plans.append(planner.plan(PlannerInput(start, vmap, robot, replan_index=len(plans))))

    total = time_median(replan, device, args.repeats, args.warmup)
    timed = plans[args.warmup:]
    steps = {name: statistics.median(p.timings[name] for p in timed) for name in STEPS}
    step_sum = sum(steps.values())
    rows = [[name, steps[name] * 1e3, f"{100 * steps[name] / step_sum:.1f} %"] for name in STEPS]
    rows.append(["replan (wall, median)", total * 1e3, "-"])
    last = timed[-1]
    # Duplicate paths collapse before scoring; the score of a full batch of `count` drawn
    # trajectories (candidates repeated) is the bound for maps whose paths all differ.
    poses = torch.as_tensor(np.resize(last.candidates.poses, (count,) + last.candidates.poses.shape[1:]),
                            dtype=torch.float32, device=device)
    sc = config.score
    cams = Cameras(intrinsics_from_fov(sc.fov_deg, sc.width, sc.height), pose6_to_c2w(poses).reshape(-1, 4, 4),
                   sc.width, sc.height)
    full = time_median(lambda: trajectory_scores(vmap, cams, poses.shape[1], c=1.0, gamma=sc.gamma, far=sc.far), device,
                       args.repeats, args.warmup)
    rows.append([f"score alone, {count} x 8 (no collapse)", full * 1e3, "-"])
    sizes = (f"map {'x'.join(map(str, vmap.dims))} ({voxel} m), {last.candidates.count} distinct of {count} "
             f"trajectories x 8 waypoints scored at {width}x{height} rays, {last.frontiers.count} frontier cells, "
             f"{int(last.top.traversable.sum())} traversable cells")
    text = table(["step", "ms (median)", "share"], rows)
    load = "" if device.startswith("cuda") else (f" Host load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores, "
                                                 f"{torch.get_num_threads()} torch thread(s).")
    report("bench_plan: one VISTA-Plan replan", device, text, args.record,
           notes=f"{sizes}. Medians of {args.repeats} replans after {args.warmup} warm-up; target on an H100 "
                 f"<= 20 ms per replan.{load}")


if __name__ == "__main__":
    main()
