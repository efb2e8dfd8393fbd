"""VISTA-Plan on a simulated scene: a VoxelMap built from frames rendered at the robot's start.

The robot of the simulator's easy scene turns on the spot (8 headings, the paper's
initialisation phase); the rendered depth becomes the map's point cloud and the frames its
training cameras, as VISTA-Map builds it from a splat. Relevance is the share of a voxel's
points that carry the target's ground-truth label (the semantic stage, tested elsewhere, is
not needed to test the planner).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vista.cameras import Cameras
from vista.geometry import intrinsics_from_fov
from vista.map.voxel_map import VoxelMap
from vista.plan import PlannerInput, VistaPlanner, confirmed, detect_targets
from vista.score.gain import render_gains
from vista.sim import PathFollower, make_scene, render_frames, robot_for
from vista.splat.model import backproject_depth

CONFIG = {"trajectories": {"count": 48, "waypoints": 6}, "score": {"width": 16, "height": 12}}


@pytest.fixture(scope="module")
def start_map():
    scene = make_scene("easy", seed=0)
    robot = robot_for(scene)
    s0 = scene.start_state.numpy().astype(np.float64)
    states = np.stack([np.full(8, s0[0]), np.full(8, s0[1]), s0[2] + np.arange(8) * np.pi / 4], 1)
    c2w = robot.camera_c2w(torch.as_tensor(states, dtype=torch.float32))
    K = intrinsics_from_fov(70.0, 64, 48)
    frames = render_frames(scene, Cameras(K, c2w, 64, 48), "cpu")
    points, labels = [], []
    for frame in frames:  # eight frames
        xyz, index = backproject_depth(frame.depth, frame.K, frame.c2w)
        points.append(xyz)
        labels.append(frame.labels.reshape(-1)[index])
    points, labels = torch.cat(points), torch.cat(labels)
    lower, upper = scene.bounds
    vmap = VoxelMap(lower.numpy(), upper.numpy(), 0.1, device="cpu")
    vmap.integrate_points(points)
    vmap.integrate_cameras(Cameras(K, c2w, 64, 48))
    ijk = torch.floor((points - torch.as_tensor(vmap.lower, dtype=torch.float32)) / 0.1).long()
    nx, ny, nz = vmap.dims
    linear = (ijk[:, 0] * ny + ijk[:, 1]) * nz + ijk[:, 2]
    total = torch.bincount(linear, minlength=nx * ny * nz).float()
    target = torch.bincount(linear, weights=(labels == scene.target.label_id).float(), minlength=nx * ny * nz)
    relevance = (target / total.clamp(min=1)).view(nx, ny, nz)
    return scene, robot, s0, vmap, relevance, K


def _nearest(cells_xy, xy):
    return float(np.linalg.norm(cells_xy - xy, axis=1).min())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_heads_for_unobserved_space_then_for_the_object(start_map, seed):
    scene, robot, s0, vmap, relevance, K = start_map
    target = np.array(scene.target.position[:2])
    planner = VistaPlanner.from_config({**CONFIG, "seed": seed})
    vmap.set_relevance(torch.zeros_like(relevance))
    explore = planner.plan(PlannerInput(s0, vmap, robot))
    front = explore.frontiers
    end = explore.poses[-1]
    # Nothing relevant: the robot moves to the frontier and its last view is mostly unobserved space.
    assert _nearest(front.xy, end[:2]) < _nearest(front.xy, s0[:2]) - 0.5
    views = render_gains(vmap, Cameras(K, torch.stack([robot.camera_c2w(torch.as_tensor(s, dtype=torch.float32))
                                        for s in (s0, explore.states[-1])]), 64, 48), far=6.0)
    unseen = (views.classes == 0).float().mean(dim=(1, 2))
    assert unseen[1] > 0.8 and unseen[0] < 0.1
    assert explore.candidates.image_gains[explore.best].mean() > 0.6
    # The target is relevant: the robot heads for it. At the first replans the geometric gain
    # (up to 1 per view) outweighs the semantic gain of a small object (a few percent of the
    # pixels); c decays with the replan index (c_60 = 0.95^60 = 0.046), and then it does.
    vmap.set_relevance(relevance)
    seek = planner.plan(PlannerInput(s0, vmap, robot, replan_index=60))
    assert seek.c == pytest.approx(0.95**60)
    assert np.linalg.norm(seek.poses[-1, :2] - target) < np.linalg.norm(s0[:2] - target) - 1.0
    assert seek.candidates.semantic_gains[seek.best].sum() > 0.1
    assert np.linalg.norm(seek.gmm.means - target, axis=1).min() < 0.5  # a component on the object
    # The simulator's robot follows both plans without touching anything.
    for plan in (explore, seek):
        run = PathFollower(robot, torch.as_tensor(plan.states)).run(s0, dt=0.1, max_steps=400, scene=scene)
        assert run.blocked == 0 and run.reached


def test_target_detected_but_not_confirmed_from_one_spot(start_map):
    scene, _, _, vmap, relevance, _ = start_map
    vmap.set_relevance(relevance)
    detections = detect_targets(vmap, threshold=0.5)
    target = np.array(scene.target.position[:2])
    best = min(detections, key=lambda d: np.linalg.norm(d.centroid[:2] - target))
    assert np.linalg.norm(best.centroid[:2] - target) < 0.3 and best.voxel_count >= 20
    assert best.view_bins <= 2  # seen from the start only
    assert not confirmed(best)
