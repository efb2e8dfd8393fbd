"""Planar robot: limits, camera mount, collisions (vs brute force), path following, shortest paths."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from vista.geometry import pose6_to_c2w
from vista.sim.robot import PathFollower, RobotModel, step, wrap_angle
from vista.sim.scene import make_scene
from vista.sim.shapes import Footprints


def test_step_integrates_and_clips_with_documented_rule():
    model = RobotModel(max_speed=0.5, max_yaw_rate=1.0)
    s = torch.tensor([[1.0, 2.0, 0.5], [0.0, 0.0, 3.1]])
    u = torch.tensor([[0.3, -0.2, 0.4], [3.0, 4.0, 2.5]])  # first within limits, second not
    out = model.step(s, u, 0.1)
    np.testing.assert_allclose(out[0].numpy(), [1.03, 1.98, 0.54], atol=1e-6)
    # Speed 5 scaled to 0.5 keeping the direction (0.6, 0.8); yaw rate 2.5 clamped to 1.0; wrapped.
    np.testing.assert_allclose(out[1, :2].numpy(), [0.03, 0.04], atol=1e-6)
    assert float(out[1, 2]) == pytest.approx(3.2 - 2 * math.pi, abs=1e-6)
    speed = model.clip(torch.randn(100, 3) * 5)[:, :2].norm(dim=1)
    assert float(speed.max()) <= 0.5 + 1e-6
    assert torch.equal(step(s, u, 0.1), RobotModel().step(s, u, 0.1))
    with pytest.raises(ValueError, match="dt"):
        model.step(s, u, 0.0)
    with pytest.raises(ValueError, match="u"):
        model.step(s, torch.zeros(2, 2), 0.1)
    with pytest.raises(ValueError, match="max_speed"):
        RobotModel(max_speed=-1.0)


def test_wrap_angle_range():
    angles = torch.linspace(-20, 20, 1001)
    wrapped = wrap_angle(angles)
    assert float(wrapped.min()) >= -math.pi and float(wrapped.max()) < math.pi
    np.testing.assert_allclose(torch.cos(wrapped).numpy(), torch.cos(angles).numpy(), atol=1e-5)


def test_camera_mount_height_pitch_and_heading():
    model = RobotModel(camera_height=1.3, camera_pitch=0.2)
    s = torch.tensor([[1.0, -2.0, 0.7], [0.0, 0.5, -2.0]])
    c2w = model.camera_c2w(s)
    expected = pose6_to_c2w(torch.tensor([[1.0, -2.0, 1.3, 0.0, 0.2, 0.7], [0.0, 0.5, 1.3, 0.0, 0.2, -2.0]]))
    torch.testing.assert_close(c2w, expected)
    forward = c2w[:, :3, 2]  # OpenCV z: the viewing direction
    for k in range(2):
        yaw = float(s[k, 2])
        np.testing.assert_allclose(forward[k].numpy(), [math.cos(0.2) * math.cos(yaw), math.cos(0.2) * math.sin(yaw),
                                                         -math.sin(0.2)], atol=1e-6)  # tipped down
    assert torch.allclose(c2w[:, 2, 3], torch.tensor(1.3))


def _brute_clearance(footprints: Footprints, xy: np.ndarray) -> np.ndarray:
    """Distance to the nearest footprint by dense sampling of the shapes' areas."""
    samples = []
    u = np.linspace(-1.0, 1.0, 81)
    grid = np.stack(np.meshgrid(u, u), -1).reshape(-1, 2)
    for cx, cy, hx, hy, yaw, _, _ in footprints.rects:
        c, s = math.cos(yaw), math.sin(yaw)
        local = grid * [hx, hy]
        samples.append(local @ np.array([[c, s], [-s, c]]) + [cx, cy])
    for cx, cy, r, _, _ in footprints.discs:
        inside = grid[np.linalg.norm(grid, axis=1) <= 1.0]
        samples.append(inside * r + [cx, cy])
    points = np.concatenate(samples)
    return np.linalg.norm(xy[:, None] - points[None], axis=-1).min(1)


def test_clearance_matches_brute_force():
    footprints = Footprints(np.array([[0.0, 0.0, 1.0, 0.3, 0.4, 0, 2], [2.5, 1.0, 0.2, 0.6, -1.0, 0, 2]]),
                            np.array([[-2.0, 1.5, 0.4, 0, 2]]))
    xy = np.random.default_rng(0).uniform(-3.5, 3.5, (200, 2))
    exact = footprints.clearance(xy)
    brute = _brute_clearance(footprints, xy)
    outside = exact > 0
    np.testing.assert_allclose(exact[outside], brute[outside], atol=0.03)
    assert (brute[~outside] < 0.03).all()  # inside a shape: brute distance ~ 0
    # Height bands: a shape entirely above the band does not count.
    high = Footprints(np.array([[0.0, 0.0, 1.0, 1.0, 0.0, 2.0, 2.5]]))
    assert np.isinf(high.clearance(np.zeros((1, 2)), (0.05, 1.2))).all()


def test_collision_check_against_scene():
    scene = make_scene("default", seed=0)
    model = RobotModel(radius=scene.layout.robot_radius)
    start = scene.start_state
    assert not bool(model.collides(scene, start))
    wall = torch.tensor([[0.05, 1.5, 0.0], [-5.0, -5.0, 0.0]])  # on the outer wall x = -0.05, and outside
    obj = scene.objects[0]
    inside_object = torch.tensor([[obj.position[0], obj.position[1], 0.0]])
    assert model.collides(scene, wall).all() and bool(model.collides(scene, inside_object)[0])
    # Batched states agree with the clearance definition.
    xy = np.random.default_rng(1).uniform([0, 0], [8, 3.5], (500, 2))
    states = torch.from_numpy(np.concatenate([xy, np.zeros((500, 1))], 1))
    expected = scene.clearance(xy) < model.radius
    assert np.array_equal(model.collides(scene, states).numpy(), expected)
    assert expected.any() and not expected.all()


def test_path_follower_reaches_goal_and_heading():
    model = RobotModel(max_speed=0.5, max_yaw_rate=1.0)
    waypoints = torch.tensor([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, math.pi / 2]])
    follower = PathFollower(model, waypoints, tolerance=0.05)
    run = follower.run(torch.tensor([0.0, 0.0, 0.0]), dt=0.05, max_steps=2000)
    assert run.reached and follower.done
    end = run.states[-1]
    assert float((end[:2] - waypoints[-1, :2]).norm()) <= 0.05
    assert abs(float(wrap_angle(end[2] - math.pi / 2))) <= 0.05
    # It respected the limits at every step and passed near every waypoint.
    steps = torch.diff(run.states, dim=0)
    assert float(steps[:, :2].norm(dim=1).max()) <= 0.5 * 0.05 + 1e-5
    assert float(wrap_angle(steps[:, 2]).abs().max()) <= 1.0 * 0.05 + 1e-5
    for wp in waypoints[:, :2]:
        assert float((run.states[:, :2] - wp).norm(dim=1).min()) <= 0.05 + 1e-4
    # The path length is close to the polyline's (3 m): no wandering.
    assert float(steps[:, :2].norm(dim=1).sum()) < 3.2
    with pytest.raises(ValueError, match="waypoints"):
        PathFollower(model, torch.zeros(0, 2))


def test_follower_on_shortest_path_reaches_target_without_collision():
    scene = make_scene("hard", seed=1, target="ladder", distance="close")
    grid = scene.occupancy()
    start = scene.start_state.double().numpy()
    goal_cells = np.linalg.norm(grid.cell_centres() - np.array(scene.target.position[:2]), axis=-1)
    geo = grid.geodesic(start[:2])
    candidates = np.where((goal_cells <= scene.target.approach_radius) & np.isfinite(geo), geo, np.inf)
    iy, ix = np.unravel_index(np.argmin(candidates), candidates.shape)
    goal = grid.cell_centres()[iy, ix]
    path = grid.shortest_path(start[:2], goal)
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    # The path starts at the exact start, the path distance at the start's cell centre.
    assert length == pytest.approx(scene.target.path_distance, abs=grid.resolution / math.sqrt(2.0))
    assert grid.is_free(path).all()
    model = RobotModel(radius=scene.layout.robot_radius)
    run = PathFollower(model, torch.from_numpy(path), tolerance=0.05).run(scene.start_state, dt=0.05, scene=scene)
    assert run.reached and run.blocked == 0
    assert not model.collides(scene, run.states).any()
    assert float((run.states[-1, :2].double() - torch.from_numpy(goal)).norm()) <= 0.05
    assert scene.at_target(goal[None])[0] and not scene.at_target(scene.start_state[None, :2])[0]
    with pytest.raises(ValueError, match="goal"):
        grid.shortest_path(start[:2], np.array([-5.0, -5.0]))
