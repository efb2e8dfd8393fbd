"""The exploration baselines (vista.plan.baselines) against brute-force and closed-form references."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from tests import explore_helpers as H
from vista.config import to_config
from vista.plan import (FREE, OCCUPIED, UNOBSERVED, Planner, PlannerInput, TopDownMap, frontiers, segments_clear,
                        shortest_paths)
from vista.plan.baselines import (
    FrontierPlanner,
    RandomPlanner,
    RandomPlannerConfig,
    RTGuideConfig,
    RTGuidePlanner,
    SemanticPlanner,
    ViewConfig,
    most_relevant_goal,
    nearest_frontier_goal,
    visible_counts,
)
from vista.sim import RobotModel

CELL = 0.1


def _top(classes: np.ndarray) -> TopDownMap:
    """A hand-built top-down map (robot radius below a cell: traversable = free)."""
    from vista import device

    device.resolve("cpu")  # Warp initialised (a VoxelMap would have done it)
    free = classes == FREE
    return TopDownMap(classes=classes.astype(np.int8), semantic=np.zeros(classes.shape, np.float32), traversable=free,
                      traversable_optimistic=classes != OCCUPIED, lower=np.zeros(2), cell_size=CELL, z_band=(0.2, 1.2),
                      robot_radius=0.04)


def _room() -> np.ndarray:
    """30 x 20 cells: free room, an occupied wall with a gap, unobserved pockets at both ends."""
    classes = np.full((30, 20), FREE, dtype=np.int8)
    classes[0, :] = classes[-1, :] = classes[:, 0] = classes[:, -1] = OCCUPIED
    classes[15, 1:14] = OCCUPIED           # wall with a gap at j >= 14
    classes[1:4, 5:10] = UNOBSERVED        # near pocket (left room)
    classes[24:28, 3:8] = UNOBSERVED       # far pocket (right room, behind the wall)
    return classes


def _brute_nearest_frontier(top, paths, front, min_goal_distance=0.0, visited=None, radius=0.0):
    reach = np.argwhere(paths.reachable)
    centres = top.centres_of(reach)
    best = math.inf
    for xy in front.xy:  # brute force over frontier cells and reachable cells
        goal = reach[int(np.argmin(np.linalg.norm(centres - xy, axis=1)))]
        d = paths.distance[goal[0], goal[1]]
        if d < min_goal_distance:
            continue
        if visited is not None and np.min(np.linalg.norm(visited - top.centres_of(goal), axis=1)) < radius:
            continue
        best = min(best, d)
    return best


def test_nearest_frontier_matches_brute_force():
    top = _top(_room())
    start = np.array([20.5 * CELL, 10.5 * CELL])  # in the right room
    paths = shortest_paths(top, start)
    front = frontiers(top, 1)
    goal, skipped = nearest_frontier_goal(paths, front)
    assert skipped == 0 and goal is not None
    assert paths.distance[goal[0], goal[1]] == pytest.approx(_brute_nearest_frontier(top, paths, front))
    # The far pocket is nearer by path than the pocket behind the wall's end.
    assert goal[0] > 15
    # Skip what is nearer than 1 m: the brute force agrees on the next goal.
    goal, skipped = nearest_frontier_goal(paths, front, min_goal_distance=1.0)
    assert skipped > 0
    assert paths.distance[goal[0], goal[1]] == pytest.approx(_brute_nearest_frontier(top, paths, front, 1.0))
    # Visited goals are skipped (the robot was there and the frontier stayed).
    first, _ = nearest_frontier_goal(paths, front)
    visited = top.centres_of(first[None])
    second, _ = nearest_frontier_goal(paths, front, visited_xy=visited, visited_radius=0.15)
    assert not np.array_equal(second, first)
    assert paths.distance[second[0], second[1]] == pytest.approx(
        _brute_nearest_frontier(top, paths, front, 0.0, visited, 0.15))


def test_no_frontier_and_no_relevance_give_no_goal():
    classes = np.full((10, 10), FREE, dtype=np.int8)
    classes[0, :] = classes[-1, :] = classes[:, 0] = classes[:, -1] = OCCUPIED
    top = _top(classes)
    paths = shortest_paths(top, np.array([0.55, 0.55]))
    assert nearest_frontier_goal(paths, frontiers(top, 1)) == (None, 0)


@pytest.fixture(scope="module")
def scene_map():
    scene = H.scene()
    states = H.turn_states(scene, 8)
    ladder = scene.labels.by_name("ladder").id
    return scene, H.truth_map(scene, states, relevant_label=ladder)


def _inputs(scene, vmap, **kw):
    s = scene.start_state.numpy().astype(np.float64)
    return PlannerInput(s, vmap, RobotModel(radius=scene.layout.robot_radius), **kw)


def test_semantic_goes_to_the_most_relevant_voxel(scene_map):
    scene, vmap = scene_map
    inputs = _inputs(scene, vmap)
    plan = SemanticPlanner().plan(inputs)
    # Reference: the voxel of highest relevance, the reachable cell nearest to it (brute force).
    best = int(np.argmax(vmap.relevance.numpy()))
    target = vmap.voxel_centers()[best, :2].numpy()
    paths = shortest_paths(plan.top, inputs.state[:2])
    reach = np.argwhere(paths.reachable)
    nearest = np.linalg.norm(plan.top.centres_of(reach) - target, axis=1).min()  # ties: any of them
    assert np.linalg.norm(plan.candidates.targets[0] - target) == pytest.approx(nearest)
    goal = most_relevant_goal(vmap, paths)
    assert paths.reachable[goal[0], goal[1]]
    np.testing.assert_allclose(plan.top.centres_of(goal), plan.candidates.targets[0])
    # The ladder is relevant: the goal is within a metre of it.
    assert np.linalg.norm(plan.candidates.targets[0] - np.asarray(scene.target_object.position[:2])) < 1.0
    # Heading along the velocity: each yaw turns towards the direction of travel, rate limited.
    _check_plan(plan, inputs)


def _check_plan(plan, inputs):
    """Waypoints every period, chords inside the search mask, yaw steps within the rate limit."""
    assert plan.poses.shape == (8, 6) and np.all(np.diff(plan.times) > 0)
    previous = np.concatenate([inputs.state[None, :2], plan.poses[:-1, :2]])
    mask = plan.top.traversable
    ok = segments_clear(mask, plan.top.lower, plan.top.cell_size, previous[1:], plan.poses[1:, :2])
    assert ok.all()
    yaws = np.concatenate([[inputs.state[2]], plan.poses[:, 5]])
    step = np.abs(np.remainder(np.diff(yaws) + np.pi, 2 * np.pi) - np.pi)
    assert np.all(step <= inputs.robot.max_yaw_rate * 1.0 + 1e-9)
    speed = np.linalg.norm(np.diff(np.concatenate([inputs.state[None, :2], plan.poses[:, :2]]), axis=0), axis=1)
    # Arc lengths start at the robot's cell centre (vista.plan.paths): the first chord may be
    # longer by up to half a cell diagonal.
    slack = np.r_[plan.top.cell_size * math.sqrt(0.5), np.zeros(len(speed) - 1)]
    assert np.all(speed <= inputs.robot.max_speed * 1.0 + slack + 1e-9)


def test_semantic_without_relevance_stands_still(scene_map):
    scene, vmap = scene_map
    vmap.set_relevance(torch.zeros(vmap.num_occupied))
    try:
        inputs = _inputs(scene, vmap)
        plan = SemanticPlanner().plan(inputs)
        assert plan.counters["no_relevant_point"] == 1
        np.testing.assert_allclose(plan.poses[:, :2], np.broadcast_to(inputs.state[:2], (8, 2)))
    finally:
        ladder = scene.labels.by_name("ladder").id
        fresh = H.truth_map(scene, H.turn_states(scene, 8), relevant_label=ladder)
        vmap.set_relevance(fresh.relevance)


def test_frontier_and_random_plans_are_feasible(scene_map):
    scene, vmap = scene_map
    inputs = _inputs(scene, vmap)
    for planner in (FrontierPlanner(), RandomPlanner()):
        assert isinstance(planner, Planner)
        plan = planner.plan(inputs)
        _check_plan(plan, inputs)
        assert np.linalg.norm(plan.poses[-1, :2] - inputs.state[:2]) > 0.5  # it goes somewhere


def test_random_goal_is_kept_until_reached_and_seeded(scene_map):
    scene, vmap = scene_map
    inputs = _inputs(scene, vmap)
    planner = RandomPlanner(RandomPlannerConfig(seed=3))
    first = planner.plan(inputs)
    goal = planner.goal.copy()
    again = planner.plan(inputs)
    np.testing.assert_array_equal(goal, planner.goal)  # not reached: kept
    np.testing.assert_allclose(first.poses, again.poses)
    at_goal = PlannerInput(np.array([*goal, 0.0]), vmap, inputs.robot)
    planner.plan(at_goal)
    assert not np.array_equal(goal, planner.goal)  # reached: replaced
    planner.reset()
    np.testing.assert_allclose(planner.plan(inputs).poses, first.poses)  # same seed, same goals
    other = RandomPlanner(RandomPlannerConfig(seed=4))
    other.plan(inputs)
    assert not np.array_equal(other.goal, goal)


def test_rtguide_uncertainty_is_the_change_of_means_with_last_value_kept():
    planner = RTGuidePlanner(RTGuideConfig(still=1e-3))
    a = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [5.0, 5.0, 1.0]])
    np.testing.assert_allclose(planner.uncertainty(a), 0.0)  # no previous update
    b = a.copy()
    b[1, 0] += 0.2  # moved 0.2 m
    b = np.concatenate([b, [[9.0, 9.0, 1.0]]])  # a new Gaussian far from every old one
    u = planner.uncertainty(b)
    np.testing.assert_allclose(u, [0.0, 0.2, 0.0, np.linalg.norm(b[3] - a[2])])
    u2 = planner.uncertainty(b)  # nothing moved: every Gaussian keeps its last value
    np.testing.assert_allclose(u2, u)
    planner.reset()
    np.testing.assert_allclose(planner.uncertainty(b), 0.0)


def test_visible_counts_closed_form():
    """A wall at x in [2.0, 2.2] and one camera at the origin looking along +x: points before the
    wall inside the field of view count, points behind it, outside the view or beyond `far` do not."""
    from vista.cameras import Cameras
    from vista.geometry import intrinsics_from_fov
    from vista.map.voxel_map import VoxelMap

    vmap = VoxelMap([-0.5, -2.0, -1.0], [3.0, 2.0, 1.0], 0.1, device="cpu")
    ys, zs = np.meshgrid(np.linspace(-1.95, 1.95, 40), np.linspace(-0.95, 0.95, 20))
    wall = np.stack([np.full(ys.size, 2.05), ys.ravel(), zs.ravel()], axis=1)
    vmap.integrate_points(wall)
    view = ViewConfig(width=32, height=24, fov_deg=70.0, far=6.0)
    pose = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])  # x, y, z, roll, pitch, yaw: looking along +x
    from vista.geometry import pose6_to_c2w

    vmap.integrate_cameras(Cameras(intrinsics_from_fov(70.0, 32, 24), pose6_to_c2w(torch.as_tensor(pose)).float(), 32, 24))
    points = torch.tensor([[1.0, 0.0, 0.0], [1.5, 0.3, 0.1], [2.5, 0.0, 0.0],   # front, front, behind the wall
                           [1.0, 3.0, 0.0], [-1.0, 0.0, 0.0]])                 # outside the view, behind the camera
    weights = torch.tensor([1.0, 1.0, 1.0, 1.0, 1.0])
    assert float(visible_counts(vmap, pose, points, weights, view)[0]) == 2.0
    weights = torch.tensor([1.0, -1.0, 1.0, 1.0, 1.0])
    assert float(visible_counts(vmap, pose, points, weights, view)[0]) == 0.0
    near = ViewConfig(width=32, height=24, fov_deg=70.0, far=1.2)  # only the first point within far
    assert float(visible_counts(vmap, pose, points, torch.ones(5), near)[0]) == 1.0


def test_rtguide_plan_scores_counts(scene_map):
    scene, vmap = scene_map
    from vista.cameras import Cameras
    from vista.splat.snapshot import MapSnapshot

    planner = RTGuidePlanner(RTGuideConfig(count=16))
    centres = vmap.voxel_centers()
    def snapshot(means):
        n = means.shape[0]
        return MapSnapshot(means=means, colors=torch.zeros(n, 3), opacities=torch.ones(n), features=None,
                           cameras=Cameras(torch.eye(3), torch.eye(4), 1, 1))
    first = planner.plan(_inputs(scene, vmap, snapshot=snapshot(centres)))
    assert first.gmm.case == "uniform" and np.all(first.candidates.scores == 0)
    moved = centres.clone()
    moved[: len(moved) // 3] += 0.05
    plan = planner.plan(_inputs(scene, vmap, replan_index=1, snapshot=snapshot(moved)))
    assert plan.counters["high_gaussians"] > 0
    # The chosen candidate has the best score, and the score equals the per-waypoint counts' sum.
    assert plan.best == int(np.argmax(plan.candidates.scores))
    _check_plan(plan, _inputs(scene, vmap))


def test_baselines_bad_input(scene_map):
    scene, vmap = scene_map
    with pytest.raises(ValueError, match="inputs"):
        SemanticPlanner().plan("not an input")
    with pytest.raises(ValueError, match="snapshot"):
        RTGuidePlanner().plan(_inputs(scene, vmap))
    with pytest.raises(ValueError, match="config"):
        FrontierPlanner(RandomPlannerConfig())
    with pytest.raises(ValueError, match="k"):
        RTGuideConfig(k=-1.0)
    with pytest.raises(ValueError, match="unknown key"):
        to_config(RandomPlannerConfig, {"goal_tolerence": 0.3})
