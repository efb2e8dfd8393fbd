"""VistaPlanner on a synthetic room: collision-free candidates, headings, scores, decay, seeds, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.helpers import all_devices
from tests.plan_helpers import ROBOT, U, hand_built_map, room, supersampled_clear, vista_plan
from vista.config import to_config
from vista.plan import Planner, PlannerInput, VistaPlanner, VistaPlannerConfig


def test_plan_is_collision_free_and_feasible(room_map):
    plan = vista_plan(room_map)
    top, cand = plan.top, plan.candidates
    t, p = cand.xy.shape[:2]
    assert p == 5 and t >= 2 and cand.poses.shape == (t, p, 6) and cand.scores.shape == (t,)
    assert plan.counters["targets_drawn"] == 24 and plan.counters["duplicates_collapsed"] == 24 - t
    # Every chord of every candidate, from the robot's position on, stays in traversable cells.
    start = np.broadcast_to(np.array([0.6, 1.4]), (t, 1, 2))
    a = np.concatenate([start, cand.xy[:, :-1]], axis=1).reshape(-1, 2)
    assert supersampled_clear(top.traversable, top.lower, top.cell_size, a, cand.xy.reshape(-1, 2)).all()
    cells = top.to_cell(cand.xy.reshape(-1, 2))[0]
    assert top.traversable[cells[:, 0], cells[:, 1]].all()
    # Waypoints at most max_speed x period of arc apart, so never farther apart in a straight line.
    steps = np.linalg.norm(np.diff(np.concatenate([start, cand.xy], axis=1), axis=1), axis=-1)
    assert steps.max() <= ROBOT.max_speed * 1.0 + 1e-9
    # Headings: yaw-rate limit from the robot's yaw (0) on.
    yaw = np.concatenate([np.zeros((t, 1)), cand.yaw], axis=1)
    change = np.remainder(np.diff(yaw, axis=1) + math.pi, 2 * math.pi) - math.pi
    assert np.abs(change).max() <= ROBOT.max_yaw_rate * 1.0 + 1e-9
    # Poses: camera height and pitch of the robot.
    np.testing.assert_allclose(cand.poses[..., 2], 0.8)
    np.testing.assert_allclose(cand.poses[..., 4], 0.0)
    # The chosen trajectory, its times and its score.
    assert plan.best == int(np.argmax(cand.scores))
    np.testing.assert_array_equal(plan.poses, cand.poses[plan.best])
    np.testing.assert_allclose(plan.times, 12.5 + np.arange(1, 6))
    np.testing.assert_allclose(plan.states, cand.poses[plan.best][:, [0, 1, 5]])
    assert plan.path_xy[0].tolist() == [0.6, 1.4]
    assert set(plan.timings) >= {"flatten", "frontiers", "semantic_samples", "dijkstra", "gmm",
                                 "sample_trajectories", "headings", "score", "total"}
    assert plan.frontiers.num_clusters >= 1 and plan.gmm.num_components == 3
    # The robot heads for the frontier at x = 2 m (nothing is relevant).
    assert plan.poses[-1, 0] > 1.2


def test_scores_are_the_discounted_sum_and_c_decays(room_map):
    for index in (0, 7):
        plan = vista_plan(room_map, index=index)
        cand = plan.candidates
        c = 1.0 * 0.95**index
        assert plan.c == pytest.approx(c)
        weights = 0.9 ** np.arange(4, -1, -1)  # gamma^(P - k), k = 1..P
        expected = (weights * (c * cand.image_gains + cand.semantic_gains)).sum(1)
        np.testing.assert_allclose(cand.scores, expected, rtol=1e-5)
        assert plan.replan_index == index


def test_same_seed_same_plan(room_map):
    one, two = vista_plan(room_map, seed=3), vista_plan(room_map, seed=3)
    for name in ("xy", "yaw", "poses", "scores", "targets"):
        np.testing.assert_array_equal(getattr(one.candidates, name), getattr(two.candidates, name))
    np.testing.assert_array_equal(one.poses, two.poses)
    np.testing.assert_array_equal(one.gmm.means, two.gmm.means)
    other = vista_plan(room_map, seed=4)
    assert not np.array_equal(other.candidates.targets, one.candidates.targets)
    # A later replan index draws other targets.
    later = vista_plan(room_map, seed=3, index=1)
    assert not np.array_equal(later.candidates.targets, one.candidates.targets)


def test_protocol_and_config_file():
    planner = VistaPlanner()
    assert isinstance(planner, Planner) and planner.name == "vista"
    planner.reset()
    from omegaconf import OmegaConf

    from vista.study.configs import compose

    planner_cfg = OmegaConf.to_container(compose("replay", hydra_config=False).planner)
    del planner_cfg["enabled"]  # configs/plan/vista.yaml + replay's own `enabled`
    assert to_config(VistaPlannerConfig, planner_cfg, "planner") == VistaPlannerConfig()
    with pytest.raises(ValueError, match=r"plan\.trajectories: unknown key"):
        to_config(VistaPlannerConfig, {"trajectories": {"horizon": 3}}, "plan")
    with pytest.raises(ValueError, match=r"plan\.score\.beta"):
        to_config(VistaPlannerConfig, {"score": {"beta": 1.5}}, "plan")


@all_devices
def test_bad_input_names_the_input(device):
    vmap = room(device) if device != "cpu" else room()
    with pytest.raises(ValueError, match="state: contains NaN"):
        PlannerInput(np.array([np.nan, 1.0, 0.0]), vmap, ROBOT)
    with pytest.raises(ValueError, match="state: expected shape"):
        PlannerInput(np.array([1.0, 1.0]), vmap, ROBOT)
    with pytest.raises(ValueError, match="replan_index"):
        PlannerInput(np.array([1.0, 1.0, 0.0]), vmap, ROBOT, replan_index=-1)
    with pytest.raises(ValueError, match="robot"):
        PlannerInput(np.array([1.0, 1.0, 0.0]), vmap, "robot")
    with pytest.raises(ValueError, match="start_xy.*outside the map"):
        vista_plan(vmap, state=(7.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="start_xy.*occupied"):
        vista_plan(vmap, state=(1.05, 1.45, 0.0))
    with pytest.raises(ValueError, match="z_band.*outside the grid"):
        vista_plan(vmap, map={"z_band": [0.2, 3.0]})
    blank = hand_built_map(np.full((10, 10, 8), U, dtype=np.int8), device=device)
    with pytest.raises(ValueError, match="no traversable cell"):
        vista_plan(blank, state=(0.5, 0.5, 0.0), map={"z_band": [0.1, 0.3], "blind_spot": False})
    # With the camera's blind cone, the cells under the robot count as free: a plan exists.
    plan = vista_plan(blank, state=(0.5, 0.5, 0.0), map={"z_band": [0.1, 0.3]})
    assert plan.counters["known_free_columns"] > 0


def test_a_baseline_from_the_shared_helpers(room_map):
    """The nearest-frontier rule (Yamauchi) written with the library's helpers, as issue #12's
    baselines will: a Plan through the same map rules, horizon and heading limits."""
    from vista.plan import frontiers, plan_from_goals, shortest_paths, top_down_map

    inputs = PlannerInput(np.array([0.6, 1.4, 3.0]), room_map, ROBOT, replan_index=2, time=4.0)
    top = top_down_map(inputs)
    front = frontiers(top, 3)
    paths = shortest_paths(top, inputs.state[:2])
    goals = paths.snap(front.xy)
    nearest = goals[np.argmin(paths.distance[goals[:, 0], goals[:, 1]])]
    plan = plan_from_goals(inputs, paths, nearest[None], name="frontier", waypoints=6, period=1.0, top=top,
                           frontiers=front)
    assert plan.planner == "frontier" and plan.candidates.count == 1 and plan.best == 0
    np.testing.assert_allclose(plan.times, 4.0 + np.arange(1, 7))
    xy = np.concatenate([[[0.6, 1.4]], plan.candidates.xy[0]])
    assert supersampled_clear(top.traversable, top.lower, top.cell_size, xy[:-1], xy[1:]).all()
    # Along the direction of travel, from yaw 3.0, at most max_yaw_rate x period per waypoint.
    yaw = np.concatenate([[3.0], plan.poses[:, 5]])
    change = np.remainder(np.diff(yaw) + math.pi, 2 * math.pi) - math.pi
    assert np.abs(change).max() <= ROBOT.max_yaw_rate + 1e-9
    # Each moving step turns towards its direction of travel by as much as the limit allows;
    # standing still at the goal keeps the yaw.
    travel = np.arctan2(np.diff(xy[:, 1]), np.diff(xy[:, 0]))
    moving = np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-9
    assert moving[0] and not moving[-1]
    wrap = lambda a: np.remainder(a + math.pi, 2 * math.pi) - math.pi  # noqa: E731
    before = np.abs(wrap(yaw[:-1] - travel))
    after = np.abs(wrap(yaw[1:] - travel))
    np.testing.assert_allclose(after[moving], np.maximum(before[moving] - ROBOT.max_yaw_rate, 0.0), atol=1e-9)
    np.testing.assert_allclose(change[~moving], 0.0, atol=1e-12)
    np.testing.assert_allclose(plan.path_xy[-1], top.centres_of(nearest))
    # It ends at the nearest frontier cell (within the 6 x 0.5 m horizon here).
    assert paths.distance[nearest[0], nearest[1]] == paths.distance[goals[:, 0], goals[:, 1]].min()
    np.testing.assert_allclose(plan.poses[-1, :2], top.centres_of(nearest), atol=1e-9)
