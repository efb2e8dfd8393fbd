"""The paper's reimplementation of RT-GuIDE (Tao et al. 2024) as a baseline.

    planner = RTGuidePlanner(RTGuideConfig())
    plan = planner.plan(PlannerInput(state, voxel_map, robot, replan_index=i, time=t, snapshot=snapshot))

The uncertainty of a Gaussian is the magnitude of the change of its mean between consecutive map
updates; the high-change ones (above mean + k std of the changes, k = 0.5) seed the GMM that
targets are drawn from; trajectories (sampled and headed as VISTA-Plan does) are scored by
sum over waypoints of (high-uncertainty Gaussians in view) - lambda (low-uncertainty ones,
below mean - k std), a Gaussian being in view when its mean projects inside the waypoint
camera's image within `far` and no map surface lies in front of it (the VoxelMap's rendered
depth at its pixel plus one voxel diagonal).

Gaussians carry no identity through densification (clones, splits and prunes renumber them), so
a Gaussian's change is its distance to the nearest mean of the previous update (scipy cKDTree);
a change below `still` metres counts as unchanged, and an unchanged Gaussian keeps its previous
value (RT-GuIDE's rule). At the first update there is no previous map: every change is 0, no
Gaussian is high or low, the GMM is uniform over the reachable cells and all scores tie (the
first candidate in the seeded sample order wins). Draws are seeded by (seed, replan index), as
VISTA-Plan's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch

from vista.checks import require_ints, require_non_negative
from vista.cameras import Cameras
from vista.geometry import intrinsics_from_fov, invert_rigid, pose6_to_c2w
from vista.plan.baselines.base import BaselinePlanner, HorizonConfig, Lap, ViewConfig, check_input, map_and_paths
from vista.plan.config import FrontierConfig, GMMConfig, MapConfig
from vista.plan.sampling import feasible_headings, fit_gmm, full_poses, sample_trajectories
from vista.plan.topdown import frontiers
from vista.plan.types import Candidates, Plan, PlannerInput
from vista.score.gain import render_gains

__all__ = ["RTGuideConfig", "RTGuidePlanner", "visible_counts"]


@dataclass(frozen=True)
class RTGuideConfig:
    """count: T targets drawn from the GMM; k: high / low = mean +- k std of the changes;
    lam: weight of the low-uncertainty count; still: changes below it (m) count as unchanged;
    max_gaussians: at most this many high / low Gaussians are counted (a seeded subset)."""

    name: str = "rtguide"
    seed: int = 0
    map: MapConfig = field(default_factory=MapConfig)
    horizon: HorizonConfig = field(default_factory=HorizonConfig)
    view: ViewConfig = field(default_factory=ViewConfig)
    frontiers: FrontierConfig = field(default_factory=FrontierConfig)
    gmm: GMMConfig = field(default_factory=GMMConfig)
    count: int = 256
    k: float = 0.5
    lam: float = 1.0
    still: float = 1e-4
    max_gaussians: int = 20000
    min_look_distance: float = 0.5
    camera_chunk: int = 64

    def __post_init__(self) -> None:
        require_ints(self, 0, "seed")
        require_ints(self, 1, "count", "max_gaussians", "camera_chunk")
        require_non_negative(self, "k", "lam", "still", "min_look_distance")



def visible_counts(voxel_map, poses: np.ndarray, points: torch.Tensor, weights: torch.Tensor, view: ViewConfig,
                   chunk: int = 64) -> torch.Tensor:
    """[C] sum of `weights` [G] over the points [G, 3] in view of each camera pose [C, 6]
    (inside the image within `far`, not behind the VoxelMap's rendered surface; see the module
    docstring), vectorised over cameras (in chunks) and points."""
    device = voxel_map.device
    K = intrinsics_from_fov(view.fov_deg, view.width, view.height).to(device)
    c2w = pose6_to_c2w(torch.as_tensor(poses, dtype=torch.float32, device=device).reshape(-1, 6))
    total = torch.zeros(c2w.shape[0], device=device)
    if points.shape[0] == 0:
        return total
    margin = math.sqrt(3.0) * voxel_map.voxel_size
    for start in range(0, c2w.shape[0], chunk):  # bounded [chunk, G] blocks
        block = c2w[start:start + chunk]
        render = render_gains(voxel_map, Cameras(K, block, view.width, view.height), far=view.far)
        w2c = invert_rigid(block)
        cam = torch.einsum("cij,gj->cgi", w2c[:, :3, :3], points) + w2c[:, None, :3, 3]  # [c, G, 3]
        z = cam[..., 2]
        safe = torch.where(z > 1e-6, z, torch.ones_like(z))
        u = K[0, 0] * cam[..., 0] / safe + K[0, 2]
        v = K[1, 1] * cam[..., 1] / safe + K[1, 2]
        distance = cam.norm(dim=-1)
        inside = (z > 1e-6) & (u >= 0) & (u < view.width) & (v >= 0) & (v < view.height) & (distance <= view.far)
        col = u.clamp(0, view.width - 1).long()
        row = v.clamp(0, view.height - 1).long()
        flat = (row * view.width + col)
        depth = torch.gather(render.depth.reshape(block.shape[0], -1), 1, flat)
        stopped = torch.gather(render.classes.reshape(block.shape[0], -1).long(), 1, flat) >= 0
        in_front = ~stopped | (distance <= depth + margin)
        total[start:start + chunk] = ((inside & in_front).float() * weights[None]).sum(1)
    return total


class RTGuidePlanner(BaselinePlanner):
    """The paper's RT-GuIDE baseline (module docstring). Keeps the previous map update's means."""

    config_type = RTGuideConfig

    def reset(self) -> None:
        self._previous: np.ndarray | None = None  # [M', 3] means of the last update
        self._uncertainty: np.ndarray | None = None  # [M'] their last values

    def uncertainty(self, means: np.ndarray) -> np.ndarray:
        """[M] change of every mean since the previous call (module docstring); updates the state."""
        from scipy.spatial import cKDTree

        means = np.asarray(means, dtype=np.float64).reshape(-1, 3)
        if self._previous is None or len(self._previous) == 0:
            values = np.zeros(len(means))
        else:
            distance, nearest = cKDTree(self._previous).query(means, k=1)
            values = np.where(distance < self.config.still, self._uncertainty[nearest], distance)
        self._previous, self._uncertainty = means.copy(), values.copy()
        return values

    def plan(self, inputs: PlannerInput) -> Plan:
        check_input(inputs)
        if inputs.snapshot is None:
            raise ValueError("inputs.snapshot: RT-GuIDE needs the splat's MapSnapshot (its Gaussian means)")
        cfg = self.config
        lap = Lap()
        rng = np.random.default_rng([cfg.seed, inputs.replan_index])
        vmap = inputs.voxel_map
        top, paths = map_and_paths(inputs, cfg.map, cfg.view)
        front = frontiers(top, cfg.frontiers.min_cluster_size)
        lap("map")
        means = inputs.snapshot.means.detach().cpu().numpy().astype(np.float64)
        change = self.uncertainty(means)
        mean, std = float(change.mean()) if len(change) else 0.0, float(change.std()) if len(change) else 0.0
        high = change > mean + cfg.k * std
        low = change < mean - cfg.k * std
        lap("uncertainty")
        reachable_xy = top.centres_of(np.argwhere(paths.reachable))
        gmm = fit_gmm(np.zeros((0, 2)), means[high, :2], components=cfg.gmm.components, bic_range=cfg.gmm.bic_range,
                      min_std=cfg.gmm.min_std, max_points=cfg.gmm.max_points, max_iter=cfg.gmm.max_iter,
                      reachable_xy=reachable_xy, seed=rng)
        lap("gmm")
        period = cfg.horizon.period
        robot = inputs.robot
        samples = sample_trajectories(paths, gmm, count=cfg.count, waypoints=cfg.horizon.waypoints,
                                      spacing=robot.max_speed * period, seed=rng)
        yaw = feasible_headings(samples.xy, inputs.state, gmm.means, max_yaw_step=robot.max_yaw_rate * period,
                                min_look_distance=cfg.min_look_distance)
        poses = full_poses(samples.xy, yaw, inputs.camera_height, inputs.camera_pitch)
        lap("sample_trajectories")
        counted = np.flatnonzero(high | low)
        if len(counted) > cfg.max_gaussians:
            counted = np.sort(rng.choice(counted, size=cfg.max_gaussians, replace=False))
        points = torch.as_tensor(means[counted], dtype=torch.float32, device=vmap.device)
        weights = torch.as_tensor(np.where(high[counted], 1.0, -cfg.lam), dtype=torch.float32, device=vmap.device)
        per_pose = visible_counts(vmap, poses, points, weights, cfg.view, cfg.camera_chunk)
        scores = per_pose.reshape(poses.shape[0], poses.shape[1]).sum(1).cpu().numpy().astype(np.float64)
        lap("score")
        best = int(np.argmax(scores))
        candidates = Candidates(xy=samples.xy, yaw=yaw, poses=poses, scores=scores, targets=samples.targets)
        times = inputs.time + period * np.arange(1, cfg.horizon.waypoints + 1, dtype=np.float64)
        counters = {"high_gaussians": int(high.sum()), "low_gaussians": int(low.sum()),
                    "gaussians_subsampled": int((high | low).sum() - len(counted)),
                    "duplicates_collapsed": samples.duplicates, "waypoints_pulled_back": samples.pulled_back,
                    "start_escaped": int(paths.escaped), "gmm_not_converged": int(not gmm.converged)}
        return Plan(poses=poses[best].copy(), times=times, candidates=candidates, best=best, planner=self.name,
                    replan_index=inputs.replan_index, top=top, frontiers=front, gmm=gmm,
                    path_xy=paths.path_xy(samples.goals[best]), timings=lap.done(), counters=counters)
