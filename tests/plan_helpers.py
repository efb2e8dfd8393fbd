"""Shared pieces of the planner tests: hand-built voxel maps and top-down maps, a maze, exact
segment checks, and a synthetic room with a small VISTA-Plan configuration."""

from __future__ import annotations

import numpy as np
import torch

from vista.map.voxel_map import VoxelMap
from vista.plan import PlannerInput, TopDownMap, VistaPlanner, flatten
from vista.sim.robot import RobotModel

U, F, O = 0, 1, 2


def hand_built_map(classes: np.ndarray, voxel: float = 0.1, relevance: np.ndarray | None = None, device="cpu",
                   lower=(0.0, 0.0, 0.0)) -> VoxelMap:
    """A VoxelMap whose classes are exactly `classes` [nx, ny, nz] (occupied voxels get one point
    at their centre; the free / unobserved classes are written into the grid, as no camera set
    could carve an arbitrary pattern) and whose relevance is `relevance` (occupied voxels only)."""
    classes = np.asarray(classes, dtype=np.int8)
    lower = np.asarray(lower, dtype=np.float64)
    vmap = VoxelMap(lower, lower + np.asarray(classes.shape) * voxel, voxel, device=device)
    occupied = np.argwhere(classes == O)
    if len(occupied):
        vmap.integrate_points(lower + (occupied + 0.5) * voxel)
    vmap._classes.copy_(torch.as_tensor(classes.reshape(-1), device=vmap.device))
    if relevance is not None:
        vmap.set_relevance(torch.as_tensor(relevance, dtype=torch.float32))
    return vmap


def top_from_classes(classes2d: np.ndarray, radius: float = 0.01, cell: float = 0.1) -> TopDownMap:
    """A TopDownMap flattened from a one-voxel band holding `classes2d` [nx, ny]."""
    classes = np.ones(classes2d.shape + (3,), dtype=np.int8)
    classes[:, :, 1] = classes2d
    return flatten(hand_built_map(classes, voxel=cell), (cell, 2 * cell), robot_radius=radius)


def supersampled_clear(mask, lower, cell, a, b, samples=4000):
    """Brute force: every one of `samples` points on each segment falls in a mask cell."""
    t = np.linspace(0.0, 1.0, samples)
    points = a[:, None] + t[None, :, None] * (b - a)[:, None]
    cells = np.floor((points - lower) / cell).astype(int)
    inside = np.all((cells >= 0) & (cells < np.asarray(mask.shape)), axis=-1)
    safe = np.clip(cells, 0, np.asarray(mask.shape) - 1)
    return np.all(inside & mask[safe[..., 0], safe[..., 1]], axis=1)


def maze():
    """A 9 x 7 maze: one corridor from (1, 1) to (7, 5), walls elsewhere."""
    rows = [
        "#########",
        "#.......#",
        "#######.#",
        "#.......#",
        "#.#######",
        "#.......#",
        "#########",
    ]
    grid = np.array([[O if c == "#" else F for c in row] for row in rows], dtype=np.int8)
    return grid[::-1].T.copy()  # [nx, ny]: row 0 of the text is the top (largest y)


SMALL = {"trajectories": {"count": 24, "waypoints": 5, "period": 1.0},
         "score": {"width": 16, "height": 12, "far": 3.0}, "gmm": {"components": 3}}


ROBOT = RobotModel(max_speed=0.5, max_yaw_rate=0.6, radius=0.2, camera_height=0.8)


def room(device="cpu"):
    """A 4 x 3 m room (walls, a pillar), observed free for x < 2 m and unobserved beyond."""
    classes = np.full((40, 30, 12), U, dtype=np.int8)
    classes[:20] = F
    classes[[0, -1], :, :] = O
    classes[:, [0, -1], :] = O
    classes[9:12, 12:16, :] = O  # a pillar
    classes[:, :, 0] = O  # the floor, left out by the band
    relevance = np.zeros(classes.shape, dtype=np.float32)
    return hand_built_map(classes, relevance=relevance, device=device)


def vista_plan(vmap, state=(0.6, 1.4, 0.0), index=0, seed=0, **overrides):
    values = {**SMALL, "seed": seed, **overrides}
    return VistaPlanner.from_config(values).plan(PlannerInput(np.array(state), vmap, ROBOT, replan_index=index,
                                                              time=12.5))
