"""Shared voxel-map scenes of the map and score tests: a wall and a box seen by two cameras, ring
candidates around it, and the 3 x 3 "hole" map with its candidates."""

from __future__ import annotations

import numpy as np
import torch

from vista.cameras import Cameras
from vista.geometry import look_at
from vista.map.voxel_map import VoxelMap

K_SMALL = np.array([[6.0, 0.0, 4.0], [0.0, 6.0, 3.0], [0.0, 0.0, 1.0]])  # 8 x 6 images


def voxel_scene(device, seed=0):
    """A 8 x 8 x 4 grid (0.25 m) holding a wall and a box, plus two training cameras."""
    rng = np.random.default_rng(seed)
    vmap = VoxelMap([0.0, 0.0, 0.0], [2.0, 2.0, 1.0], 0.25, device=device)
    wall = np.stack([np.full(400, 1.1), rng.uniform(0.3, 1.7, 400), rng.uniform(0.05, 0.95, 400)], 1)
    box = rng.uniform([0.3, 0.3, 0.1], [0.7, 0.7, 0.4], size=(200, 3))
    points = np.concatenate([wall, box])
    colors = rng.random((len(points), 3))
    features = rng.normal(size=(len(points), 5))
    vmap.integrate_points(points, colors, features)
    eyes = np.array([[3.03, 1.01, 0.52], [1.61, -1.47, 0.63]])  # off the voxel lattice: no exact ties
    c2w = look_at(eyes, np.array([[1.0, 1.0, 0.5]] * 2)).numpy()
    return vmap, points, colors, features, c2w


def ring_candidates(n, seed):
    rng = np.random.default_rng(seed)
    angle = rng.uniform(0, 2 * np.pi, n)
    eyes = np.stack([1.0 + 2.5 * np.cos(angle), 1.0 + 2.5 * np.sin(angle), rng.uniform(0.2, 0.8, n)], 1)
    targets = rng.uniform([0.6, 0.6, 0.3], [1.4, 1.4, 0.7], size=(n, 3))
    return look_at(eyes, targets).numpy()


def hole_map(device) -> VoxelMap:
    """3 x 3 x 1 grid of 1 m voxels, no points: 8 one-pixel training cameras in the outer voxels
    look outwards and carve them, so the centre voxel (1, 1, 0) is the one unobserved voxel."""
    vmap = VoxelMap([0.0, 0.0, 0.0], [3.0, 3.0, 1.0], 1.0, device=device)
    ring = [(i, j) for i in range(3) for j in range(3) if (i, j) != (1, 1)]
    eyes = np.array([[i + 0.5, j + 0.5, 0.5] for i, j in ring])
    outward = eyes + 10.0 * (eyes - [1.5, 1.5, 0.5])
    vmap.integrate_cameras(Cameras([[100.0, 0, 0.5], [0, 100.0, 0.5], [0, 0, 1]], look_at(eyes, outward), 1, 1))
    return vmap


HOLE_K = np.array([[100.0, 0.0, 2.0], [0.0, 100.0, 2.0], [0.0, 0.0, 1.0]])  # 4 x 4, +-1 deg


def hole_candidates(count: int = 8) -> torch.Tensor:
    """Cameras 10 m from the hole at azimuths 0, 45, ... deg, all looking at its centre."""
    azimuth = np.arange(count) * 2 * np.pi / count
    eyes = np.stack([1.5 + 10 * np.cos(azimuth), 1.5 + 10 * np.sin(azimuth), np.full(count, 0.5)], 1)
    return look_at(eyes, np.tile([1.5, 1.5, 0.5], (count, 1)))
