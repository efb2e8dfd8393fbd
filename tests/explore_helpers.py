"""Shared pieces of the explore tests: small scenes, the tiny study config, maps from rendered depth."""

from __future__ import annotations

import functools

import numpy as np
import torch

TINY = ["+preset=tiny", "log.rerun=false", "device=cpu"]


@functools.cache
def scene(name: str = "easy", seed: int = 0, target: str = "ladder", distance: str = "close", rooms=(2, 1)):
    """A small generated scene (cached per process)."""
    from vista.sim import make_scene

    return make_scene(name, seed=seed, target=target, distance=distance, rooms=tuple(rooms), room_size=(4.0, 4.0))


def tiny_config(*overrides: str):
    """The explore config composed as the entry point does, with the tiny preset."""
    from vista.explore.study import compose

    return compose([*TINY, *overrides])


def truth_map(scene, states, *, width: int = 32, height: int = 24, voxel_size: float = 0.1, relevant_label=None):
    """A VoxelMap built from exact rendered depth at robot states [N, 3] (no splat): the points
    are the back-projected pixels, the cameras the rendered views; relevance 1 on voxels holding
    points of `relevant_label`, else 0."""
    from vista.map.voxel_map import VoxelMap
    from vista.sim import robot_for
    from vista.sim.render import intrinsics_from_fov
    from vista.splat.model import backproject_depth

    model = robot_for(scene)
    K = intrinsics_from_fov(70.0, width, height)
    c2w = model.camera_c2w(torch.as_tensor(np.asarray(states), dtype=torch.float32))
    views = scene.renderer("cpu").render(K, c2w, width, height)
    points, labels = [], []
    for b in range(c2w.shape[0]):  # a few test views
        xyz, index = backproject_depth(views.depth[b], K, c2w[b])
        points.append(xyz)
        labels.append(views.labels[b].reshape(-1)[index])
    points, labels = torch.cat(points), torch.cat(labels)
    lower, upper = scene.bounds
    vmap = VoxelMap([float(lower[0]) - 0.2, float(lower[1]) - 0.2, -0.1], [float(upper[0]) + 0.2, float(upper[1]) + 0.2, 2.3],
                    voxel_size, device="cpu")
    vmap.integrate_points(points, torch.full_like(points, 0.5))
    vmap.integrate_cameras(K, c2w, width, height)
    if relevant_label is not None:
        from vista.semantic.relevance import voxel_relevance_from_points

        voxel_relevance_from_points(vmap, points, (labels == relevant_label).float())
    return vmap


def turn_states(scene, count: int = 8) -> np.ndarray:
    """[count, 3] states turning on the spot at the scene's start."""
    s0 = scene.start_state.numpy().astype(np.float64)
    yaw = s0[2] + np.linspace(0.0, 2 * np.pi, count, endpoint=False)
    return np.stack([np.full(count, s0[0]), np.full(count, s0[1]), yaw], axis=1)
