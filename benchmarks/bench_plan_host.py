"""VISTA-Plan's host-side steps alone (flatten, GMM fit, trajectory sampling) on bench_plan's map.

Each step runs on the inputs of replans 0 .. indices-1 (the planner's seeded draws for that
replan), `--repeats` calls each; the figure is the median over the replans of each one's
fastest call, in wall and in process CPU time, which a busy shared CPU disturbs less than
bench_plan's one pass per replan.

    python -m benchmarks.bench_plan_host --device cpu --torch-threads 1 --record
    python -m benchmarks.bench_plan_host --device cpu --small --torch-threads 1
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np
import torch

from benchmarks.bench_plan import build_map
from benchmarks.common import parser, report, table
from vista import device as vista_device
from vista.config import to_config
from vista.plan import (
    PlannerInput,
    VistaPlannerConfig,
    fit_gmm,
    frontiers,
    sample_trajectories,
    semantic_samples,
    shortest_paths,
    top_down_map,
)


def _fastest(fn, repeats: int) -> tuple[tuple[float, float], object]:
    """((fastest wall time, fastest CPU time of this process) in seconds, fn's output)."""
    wall, cpu, out = [], [], None
    for _ in range(repeats):
        begin, begin_cpu = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - begin)
        cpu.append(time.process_time() - begin_cpu)
    return (min(wall), min(cpu)), out


def main() -> None:
    options = parser(__doc__.splitlines()[0])
    options.add_argument("--torch-threads", type=int, default=None, help="torch intra-op threads")
    options.add_argument("--indices", type=int, default=16, help="replan indices whose inputs are timed")
    options.set_defaults(repeats=5)
    args = options.parse_args()
    if args.torch_threads is not None:
        torch.set_num_threads(args.torch_threads)
    device = vista_device.resolve(args.device)
    voxel, count = (0.2, 64) if args.small else (0.1, 256)
    vmap, robot, start = build_map(voxel, device, np.random.default_rng(0))
    cfg = to_config(VistaPlannerConfig, {"trajectories": {"count": count, "waypoints": 8}})
    times = {"flatten": [], "gmm": [], "sample_trajectories": []}
    distinct = []
    for index in range(args.indices):  # replans, each with the planner's draws
        inputs = PlannerInput(start, vmap, robot, replan_index=index)
        t, top = _fastest(lambda: top_down_map(inputs, cfg.map, cfg.score), args.repeats)
        times["flatten"].append(t)
        front = frontiers(top, cfg.frontiers.min_cluster_size)
        rng = np.random.default_rng([cfg.seed, index])
        d_s = semantic_samples(top, cfg.semantic.top_m, cfg.semantic.samples, rng, min_value=cfg.semantic.min_value)
        paths = shortest_paths(top, inputs.state[:2], optimistic=cfg.map.optimistic)
        reachable_xy = top.centres_of(np.argwhere(paths.reachable))
        state = rng.bit_generator.state

        def gmm():
            draws = np.random.default_rng()
            draws.bit_generator.state = state
            g = cfg.gmm
            return fit_gmm(front.xy, d_s, components=g.components, bic_range=g.bic_range, min_std=g.min_std,
                           max_points=g.max_points, max_iter=g.max_iter, reachable_xy=reachable_xy, seed=draws), draws

        t, (mixture, draws) = _fastest(gmm, args.repeats)
        times["gmm"].append(t)
        after = draws.bit_generator.state

        def sample():
            draws = np.random.default_rng()
            draws.bit_generator.state = after
            return sample_trajectories(paths, mixture, count=count, waypoints=cfg.trajectories.waypoints,
                                       spacing=robot.max_speed * cfg.trajectories.period, seed=draws)

        t, samples = _fastest(sample, args.repeats)
        times["sample_trajectories"].append(t)
        distinct.append(len(samples.xy))
    rows = [[name, statistics.median(w for w, _ in v) * 1e3, statistics.median(c for _, c in v) * 1e3,
             min(w for w, _ in v) * 1e3, max(w for w, _ in v) * 1e3] for name, v in times.items()]
    sizes = (f"map {'x'.join(map(str, vmap.dims))} ({voxel} m), {count} trajectories x 8 waypoints drawn, replans "
             f"0-{args.indices - 1} ({min(distinct)}-{max(distinct)} distinct paths)")
    load = "" if device.startswith("cuda") else (f" Host load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores, "
                                                 f"{torch.get_num_threads()} torch thread(s).")
    report("bench_plan_host: VISTA-Plan's host steps alone", device,
           table(["step", "ms (median over replans)", "CPU ms (median)", "fastest replan ms", "slowest replan ms"],
                 rows), args.record,
           notes=f"{sizes}. Each replan's step: the fastest of {args.repeats} calls, in wall time and in this "
                 f"process's CPU time (less disturbed by other jobs on the cores).{load}")


if __name__ == "__main__":
    main()
