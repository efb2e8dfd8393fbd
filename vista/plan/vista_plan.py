"""VISTA-Plan (paper Sec. IV-C, Algorithm 1): the receding-horizon informative planner.

    planner = VistaPlanner(VistaPlannerConfig())             # or to_config(VistaPlannerConfig, cfg.plan)
    plan = planner.plan(PlannerInput(state, voxel_map, robot, replan_index=i, time=t))

One replan, each step a named library function (timed in `Plan.timings`): flatten (through
vista.plan.top_down_map, the rules every planner shares) -> frontiers -> semantic_samples ->
shortest_paths (Dijkstra) -> fit_gmm ->
sample_trajectories -> feasible_headings -> full_poses -> trajectory_scores (one batched launch)
-> the best trajectory.

Decisions:
- c decay: c_i = c_0 beta^i (`geometric_weight`), the paper's text ("decay c with parameter
  beta and replanning index i"), not Algorithm 1's compounding update (docs/decisions.md,
  vista/plan/vista_plan.py): a plan is a function of its input alone. `score.c_min` (default 0)
  puts a floor under it.
- Randomness: numpy Generator seeded with (config.seed, replan_index): semantic samples, the
  GMM's subset and initialisation, the targets. Same config and input, same plan.
- Ties between equal scores go to the first candidate in sample order (np.argmax), i.e. to a
  seeded random one.
- The robot's current position counts as visited (its body is there: known free, see flatten).
- The blind cones under and over the robot's camera (`map.blind_spot`, on by default) use the
  scoring camera's field of view and the robot's camera height and pitch: the robot's real camera is
  assumed to have the scoring camera's field of view.
- Waypoints are `period` seconds apart (spacing = max_speed x period); the plan's times are
  time + period x (1 .. P).
"""

from __future__ import annotations

import math
import time as _time

import numpy as np
import torch

from vista.cameras import Cameras
from vista.geometry import intrinsics_from_fov, pose6_to_c2w
from vista.config import to_config
from vista.plan.config import VistaPlannerConfig
from vista.plan.paths import shortest_paths
from vista.plan.sampling import feasible_headings, fit_gmm, full_poses, sample_trajectories, semantic_samples
from vista.plan.common import top_down_map
from vista.plan.topdown import frontiers
from vista.plan.types import Candidates, Plan, PlannerInput
from vista.score.gain import trajectory_scores

__all__ = ["VistaPlanner", "geometric_weight"]


def geometric_weight(c0: float, beta: float, replan_index: int, floor: float = 0.0) -> float:
    """c_i = max(c_0 beta^i, floor), the geometric weight of VISTA-Score at replan i (see the module
    docstring; floor 0 is the paper's schedule)."""
    if isinstance(replan_index, bool) or not isinstance(replan_index, (int, np.integer)) or replan_index < 0:
        raise ValueError(f"replan_index: expected an int >= 0, got {replan_index!r}")
    if not (math.isfinite(c0) and math.isfinite(beta) and math.isfinite(floor)):
        raise ValueError(f"c0, beta, floor: expected finite numbers, got {c0!r}, {beta!r}, {floor!r}")
    return max(float(c0) * float(beta) ** int(replan_index), float(floor))


class VistaPlanner:
    """VISTA-Plan behind the `vista.plan.Planner` protocol (stateless between replans).

    Args:
        config: VistaPlannerConfig (None: the defaults, those of configs/plan/vista.yaml).
    """

    def __init__(self, config: VistaPlannerConfig | None = None):
        self.config = config or VistaPlannerConfig()
        if not isinstance(self.config, VistaPlannerConfig):
            raise ValueError(f"config: expected a VistaPlannerConfig, got {type(self.config).__name__}")
        self.name = self.config.name

    @classmethod
    def from_config(cls, values) -> VistaPlanner:
        """From a mapping (e.g. the Hydra `plan` group as a dict)."""
        return cls(to_config(VistaPlannerConfig, values, "plan"))

    def reset(self) -> None:
        """Nothing to forget: every plan depends on its input alone."""

    def plan(self, inputs: PlannerInput) -> Plan:
        """One replan of Algorithm 1 (see the module docstring)."""
        if not isinstance(inputs, PlannerInput):
            raise ValueError(f"inputs: expected a PlannerInput, got {type(inputs).__name__}")
        cfg = self.config
        robot = inputs.robot
        vmap = inputs.voxel_map
        timings: dict[str, float] = {}
        begin = clock = _time.perf_counter()

        def lap(name: str) -> None:
            nonlocal clock
            now = _time.perf_counter()
            timings[name] = now - clock
            clock = now

        rng = np.random.default_rng([cfg.seed, inputs.replan_index])
        state = inputs.state
        top = top_down_map(inputs, cfg.map, cfg.score)
        lap("flatten")
        front = frontiers(top, cfg.frontiers.min_cluster_size)
        lap("frontiers")
        d_s = semantic_samples(top, cfg.semantic.top_m, cfg.semantic.samples, rng, min_value=cfg.semantic.min_value)
        lap("semantic_samples")
        paths = shortest_paths(top, state[:2], optimistic=cfg.map.optimistic)
        lap("dijkstra")
        reachable_xy = top.centres_of(np.argwhere(paths.reachable))
        gmm = fit_gmm(front.xy, d_s, components=cfg.gmm.components, bic_range=cfg.gmm.bic_range,
                      min_std=cfg.gmm.min_std, max_points=cfg.gmm.max_points, max_iter=cfg.gmm.max_iter,
                      reachable_xy=reachable_xy, seed=rng)
        lap("gmm")
        period = cfg.trajectories.period
        samples = sample_trajectories(paths, gmm, count=cfg.trajectories.count, waypoints=cfg.trajectories.waypoints,
                                      spacing=robot.max_speed * period, seed=rng)
        lap("sample_trajectories")
        look_at = np.concatenate([front.cluster_centroids, gmm.means])
        yaw = feasible_headings(samples.xy, state, look_at, max_yaw_step=robot.max_yaw_rate * period,
                                min_look_distance=cfg.headings.min_look_distance)
        lap("headings")
        poses = full_poses(samples.xy, yaw, inputs.camera_height, inputs.camera_pitch)
        c = geometric_weight(cfg.score.c, cfg.score.beta, inputs.replan_index, cfg.score.c_min)
        sc = cfg.score
        c2w = pose6_to_c2w(torch.as_tensor(poses, dtype=torch.float32, device=vmap.device))
        cameras = Cameras(intrinsics_from_fov(sc.fov_deg, sc.width, sc.height), c2w.reshape(-1, 4, 4), sc.width,
                          sc.height)
        scores, gains, semantics = trajectory_scores(vmap, cameras, poses.shape[1], c=c, gamma=sc.gamma, far=sc.far,
                                                     pixel_stride=sc.pixel_stride, return_gains=True)
        scores = scores.cpu().numpy().astype(np.float64)
        lap("score")
        best = int(np.argmax(scores))
        candidates = Candidates(xy=samples.xy, yaw=yaw, poses=poses, scores=scores, targets=samples.targets,
                                image_gains=gains.cpu().numpy(), semantic_gains=semantics.cpu().numpy())
        path_xy = paths.path_xy(samples.goals[best])
        times = inputs.time + period * np.arange(1, cfg.trajectories.waypoints + 1, dtype=np.float64)
        lap("select")
        timings["total"] = _time.perf_counter() - begin
        counters = {
            "targets_drawn": samples.drawn,
            "duplicates_collapsed": samples.duplicates,
            "waypoints_pulled_back": samples.pulled_back,
            "frontier_clusters_dropped": front.dropped_clusters,
            "frontier_cells_dropped": front.dropped_cells,
            "known_free_columns": top.known_free,
            "start_escaped": int(paths.escaped),
            "gmm_not_converged": int(not gmm.converged),
            "gmm_points_left_out": int(len(front.xy) + len(d_s) - gmm.num_points),
        }
        return Plan(poses=poses[best].copy(), times=times, candidates=candidates, best=best, planner=self.name,
                    replan_index=inputs.replan_index, c=c, top=top, frontiers=front, gmm=gmm, path_xy=path_xy,
                    timings=timings, counters=counters)
