"""The RobotInterface over its three implementations: the simulated robot (collisions, sim
clock), the Spot adapter against the simulated client, and make_robot (sim, spot, and mavlink
with the fake vehicle on loopback) driven by the same episode-style loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from vista.robot import SimulatedRobot, SimulatedSpotClient, SpotAdapter, check_waypoints, make_robot
from vista.robot.spot import SpotConfig, leg_times, yaw_roll_pitch
from vista.sim.robot import PathFollower


@pytest.fixture(scope="module")
def scene():
    from vista.sim import make_scene

    return make_scene("default", seed=0)


def _episode(robot, waypoints, dt: float, budget: float):
    """What an episode loop does: send a plan, advance, read the state back."""
    assert robot.send_trajectory(waypoints)
    states = [robot.state()]
    while not states[-1].done and states[-1].time < budget:
        states.append(robot.advance(dt))
    return states


def test_waypoint_layouts():
    np.testing.assert_allclose(check_waypoints([[1, 2, 0.5]], 1.2), [[1, 2, 1.2, 0.5]])
    np.testing.assert_allclose(check_waypoints(torch.tensor([[1.0, 2, 3, 0.5]]), 0.0), [[1, 2, 3, 0.5]])
    np.testing.assert_allclose(check_waypoints([[1, 2, 3, 0.1, 0.2, 0.5]], 0.0), [[1, 2, 3, 0.5]])
    for bad, match in (([[1, 2]], "shape"), ([], "shape"), ([[1, 2, np.inf]], "NaN"), ("abc", "numeric")):
        with pytest.raises(ValueError, match=match):
            check_waypoints(bad, 0.0)


def test_simulated_robot_matches_path_follower_and_counts_collisions(scene):
    """Same trajectory as PathFollower.run in the same steps (the reference), on the sim clock."""
    from vista.sim import robot_for

    model = robot_for(scene)
    start = scene.start_state.double()
    goal = start.numpy()[:2] + np.array([1.2, 0.4])
    path = scene.occupancy().shortest_path(start.numpy()[:2], goal)
    waypoints = np.concatenate([path, np.zeros((len(path), 1))], 1)
    robot = SimulatedRobot(model, start, scene, {"step": 0.05})
    states = _episode(robot, waypoints, dt=0.25, budget=60.0)
    reference = PathFollower(model, waypoints[:, [0, 1, 2]]).run(start, dt=0.05, scene=scene)
    assert states[-1].done and reference.reached
    np.testing.assert_allclose(states[-1].planar, reference.states[-1].numpy(), atol=1e-5)
    assert states[-1].time == pytest.approx(math.ceil((len(reference.states) - 1) * 0.05 / 0.25) * 0.25)
    assert states[-1].hold_reason == "goal_reached" and states[-1].collisions == 0
    # Into a wall: refused steps are counted, the robot never enters the obstacle.
    wall = SimulatedRobot(model, start, scene, {"step": 0.05})
    grid = scene.occupancy()
    blocked = grid.cell_centres()[grid.clearance < -0.1]  # inside an obstacle
    target = blocked[np.argmin(np.linalg.norm(blocked - start.numpy()[:2], axis=1))]
    wall.send_trajectory([[target[0], target[1], 0.0]])
    for _ in range(40):
        state = wall.advance(0.1)
    assert state.collisions > 0 and [e.kind for e in wall.events].count("collision") >= 1
    assert scene.clearance(state.planar[None, :2])[0] >= model.radius - 1e-6
    wall.hold()
    assert wall.advance(1.0).velocity.tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="collides"):
        SimulatedRobot(model, [target[0], target[1], 0.0], scene)
    with pytest.raises(ValueError, match="dt"):
        wall.advance(-1.0)


def test_spot_adapter_against_the_simulated_client():
    client = SimulatedSpotClient(start=(0.0, 0.0, 0.0))
    spot = SpotAdapter(client, SpotConfig(max_speed=0.5, max_yaw_rate=0.8))
    waypoints = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, math.pi / 2]])
    states = _episode(spot, waypoints, dt=0.1, budget=20.0)
    assert states[-1].done and np.linalg.norm(states[-1].planar[:2] - [1.0, 1.0]) <= 0.1
    # The SE2 trajectory sent: the waypoints (x, y, heading) in odom, timed leg by leg.
    _, reference, times, end_time = client.commands[0]
    np.testing.assert_allclose(reference[1:], waypoints)
    np.testing.assert_allclose(times[1:], [max(1.0 / 0.5, 0.0), 2.0 + max(1.0 / 0.5, (math.pi / 2) / 0.8)])
    assert end_time == pytest.approx(times[-1] + spot.end_slack)
    spot.hold()
    assert client.stops == 1 and spot.state().hold_reason == "commanded"
    # yaw from the body quaternion.
    half = 0.6 / 2
    assert yaw_roll_pitch([math.cos(half), 0, 0, math.sin(half)]) == pytest.approx((0.6, 0.0, 0.0))
    np.testing.assert_allclose(leg_times(np.zeros(3), np.array([[0.0, 0.0, 1.6]]), 1.0, 0.8), [2.0])


@pytest.mark.parametrize("name", ["sim", "spot", "mavlink"])
def test_make_robot_runs_the_same_closed_loop(scene, name):
    """One loop for every robot: a shortest path on the occupancy grid, sent as (x, y, yaw)
    waypoints; the state read back reaches the goal. robot=mavlink flies the fake PX4 vehicle
    over MAVLink on loopback (wall clock, so a faster vehicle keeps the test short)."""
    from vista.study.explore import compose

    cfg = compose([f"robot={name}"]).robot  # configs/robot/<name>.yaml on its schema
    if name == "mavlink":
        cfg.vehicle.max_speed = 1.5
        cfg.bridge.prestream = 0.2
        cfg.bridge.lookahead = 0.6
    start = scene.start_state.numpy().astype(np.float64)
    goal = start[:2] + np.array([1.0, 0.3])
    path = scene.occupancy().shortest_path(start[:2], goal)
    heading = np.arctan2(np.diff(path[:, 1]), np.diff(path[:, 0]))
    waypoints = np.concatenate([path[1:], heading[:, None]], 1)
    with make_robot(cfg, scene=scene) as robot:
        assert robot.clock == ("wall" if name == "mavlink" else "sim")
        first = robot.state()
        if name == "mavlink":
            assert robot.fake_vehicle.armed and first.position[2] == pytest.approx(robot.default_height, abs=0.2)
        states = _episode(robot, waypoints, dt=0.1, budget=first.time + 30.0)
        last = states[-1]
        assert last.done, robot.events
        assert np.linalg.norm(last.position[:2] - goal) <= 0.16
        assert abs((last.yaw - heading[-1] + math.pi) % (2 * math.pi) - math.pi) <= 0.11
        assert last.time > first.time
    with pytest.raises(ValueError, match="robot.name"):
        make_robot({"name": "boat"}, scene=scene)


def test_bosdyn_client_builds_sdk_commands_against_a_simulated_robot():
    """BosdynSpotClient with the real SDK's protobufs and a simulated bosdyn Robot (no hardware):
    the body pose comes from the odom -> body edge, the SE2 trajectory carries the waypoints and
    leg times in odom, hold sends a stop. Runs where the optional `spot` extra is installed."""
    pytest.importorskip("bosdyn.client", reason="bosdyn-client not installed (optional extra: pip install 'vista[spot]')")
    from bosdyn.api import robot_state_pb2
    from google.protobuf.timestamp_pb2 import Timestamp

    from vista.robot import BosdynSpotClient

    class Commands:
        def __init__(self):
            self.sent = []

        def robot_command(self, command, end_time_secs=None):
            self.sent.append((command, end_time_secs))

    class States:
        def get_robot_state(self):
            state = robot_state_pb2.RobotState()
            edges = state.kinematic_state.transforms_snapshot.child_to_parent_edge_map
            edges["odom"].parent_frame_name = ""
            body = edges["body"]
            body.parent_frame_name = "odom"
            body.parent_tform_child.position.x, body.parent_tform_child.position.y = 1.0, 2.0
            body.parent_tform_child.rotation.w, body.parent_tform_child.rotation.z = math.cos(0.25), math.sin(0.25)
            return state

    class TimeSync:
        def robot_timestamp_from_local_secs(self, secs):
            stamp = Timestamp()
            stamp.FromNanoseconds(int(secs * 1e9))
            return stamp

    class Robot:
        commands, states, time_sync = Commands(), States(), TimeSync()

        def ensure_client(self, name):
            return self.commands if name == "robot-command" else self.states

    robot = Robot()
    spot = SpotAdapter(BosdynSpotClient(robot), SpotConfig(max_speed=0.5, max_yaw_rate=0.8))
    state = spot.state()
    np.testing.assert_allclose(state.position[:2], [1.0, 2.0])
    assert state.yaw == pytest.approx(0.5)
    spot.send_trajectory([[2.0, 2.0, 0.5], [2.0, 3.0, 1.5]])
    command, end_time = robot.commands.sent[0]
    request = command.synchronized_command.mobility_command.se2_trajectory_request
    points = [(p.pose.position.x, p.pose.position.y, p.pose.angle, p.time_since_reference.ToNanoseconds() * 1e-9)
              for p in request.trajectory.points]
    assert request.se2_frame_name == "odom"
    np.testing.assert_allclose(points, [[2.0, 2.0, 0.5, 2.0], [2.0, 3.0, 1.5, 4.0]], atol=1e-9)
    spot.hold()
    assert robot.commands.sent[-1][0].full_body_command.HasField("stop_request")
