"""PX4 offboard bridge against the fake vehicle over MAVLink on loopback UDP (127.0.0.1 only).

Every wait has a deadline; wall-clock bounds carry margins for a loaded 2-core machine.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import torch

from vista.geometry import rotation_rpy
from vista.robot.fake_vehicle import FakeVehicle
from vista.robot.px4 import BridgeConfig, OffboardBridge, attitude_frd_ned_to_flu_enu, enu_to_ned_setpoint

FENCE = [[-1.0, -1.0, -0.5], [9.0, 4.5, 3.0]]


def _wait(condition, timeout: float, step: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(step)
    return bool(condition())


def _track(bridge, condition, timeout: float) -> bool:
    """Advance the bridge (the planner stays alive) until `condition()` or the timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        bridge.advance(0.02)
    return bool(condition())


@pytest.fixture
def link():
    """(bridge, vehicle): connected, in OFFBOARD and armed, the vehicle on the ground at (0.5, 0.5)."""
    bridge = OffboardBridge(BridgeConfig(url="udpin:127.0.0.1:0", geofence=FENCE, altitude=1.0, prestream=0.2,
                                         lookahead=0.6, connect_timeout=5.0))
    vehicle = FakeVehicle(f"udpout:127.0.0.1:{bridge.local_port}", start=(0.5, 0.5, 0.0), yaw=0.3, config={"max_speed": 1.5}).start()
    try:
        bridge.connect()
        yield bridge, vehicle
    finally:
        bridge.close()
        vehicle.stop()


def _fly(bridge, vehicle):
    bridge.start_offboard()
    bridge.arm()
    assert vehicle.armed and vehicle.offboard


def test_attitude_and_position_conversion_against_rotation_matrices():
    """FRD-in-NED (roll, pitch, yaw) -> FLU-in-ENU equals P R_ned_frd F as matrices
    (P swaps x, y and negates z; F flips body y, z), for random attitudes."""
    rng = np.random.default_rng(0)
    P = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    F = np.diag([1.0, -1.0, -1.0])
    for roll, pitch, yaw in rng.uniform([-1.0, -1.2, -math.pi], [1.0, 1.2, math.pi], (50, 3)):
        r_ned = rotation_rpy(*(torch.tensor(v, dtype=torch.float64) for v in (roll, pitch, yaw))).numpy()
        converted = attitude_frd_ned_to_flu_enu(roll, pitch, yaw)
        r_enu = rotation_rpy(*(torch.tensor(v, dtype=torch.float64) for v in converted)).numpy()
        np.testing.assert_allclose(r_enu, P @ r_ned @ F, atol=1e-12)
    ned, yaw_ned = enu_to_ned_setpoint([1.0, 2.0, 3.0], 0.25)
    np.testing.assert_allclose(ned, [2.0, 1.0, -3.0])
    assert yaw_ned == pytest.approx(math.pi / 2 - 0.25)
    assert enu_to_ned_setpoint([0, 0, 0], math.pi)[1] == pytest.approx(-math.pi / 2)  # wrapped


def test_setpoint_rate_frame_round_trip_and_no_arming_unless_told(link):
    bridge, vehicle = link
    time.sleep(0.3)
    assert not vehicle.armed and not vehicle.offboard  # streaming since connect, but nothing commanded
    _fly(bridge, vehicle)
    goal = np.array([1.5, 1.0, 1.0, 0.7])
    assert bridge.send_trajectory([goal])
    window_start = time.monotonic()
    assert _track(bridge, lambda: bridge.state().done, 10.0), bridge.events
    time.sleep(max(0.0, 1.0 - (time.monotonic() - window_start)))
    window_end = time.monotonic()
    stamps = np.array([s[0] for s in vehicle.setpoints if window_start <= s[0] <= window_end])
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert rate >= 10.0, rate
    # The last setpoints are the goal in NED: (north, east, down) = (y, x, -z), yaw_ned = pi/2 - yaw.
    _, x, y, z, yaw = vehicle.setpoints[-1]
    np.testing.assert_allclose([x, y, z], [goal[1], goal[0], -goal[2]], atol=1e-6)
    assert yaw == pytest.approx(math.pi / 2 - goal[3], abs=1e-6)
    # NED state back to ENU: the bridge's state is where the vehicle is, at the goal.
    time.sleep(0.1)
    state = bridge.state()
    np.testing.assert_allclose(state.position, vehicle.position_enu, atol=0.02)
    np.testing.assert_allclose(state.position, goal[:3], atol=bridge.config.tolerance)
    assert abs(state.yaw - vehicle.yaw_enu) < 0.02 and abs(state.yaw - goal[3]) <= bridge.config.yaw_tolerance
    assert state.mode == "holding" and state.hold_reason == "goal_reached" and state.age < 0.5
    assert vehicle.ignored_setpoints == 0
    kinds = [e.kind for e in bridge.events]
    assert kinds.index("offboard") < kinds.index("armed") < kinds.index("trajectory") < kinds.index("goal_reached")


def test_link_loss_holds_within_half_a_second(link):
    bridge, vehicle = link
    _fly(bridge, vehicle)
    assert bridge.send_trajectory([[8.0, 4.0, 1.0, 0.0]])
    assert _track(bridge, lambda: np.linalg.norm(vehicle.position_enu[:2] - [0.5, 0.5]) > 0.3, 5.0)
    bridge.keepalive()
    dropped = time.monotonic()
    vehicle.drop_link(True)
    while time.monotonic() - dropped < 2.0 and bridge.state().hold_reason != "link_lost":
        bridge.keepalive()
        time.sleep(0.005)
    latency = time.monotonic() - dropped
    assert bridge.state().hold_reason == "link_lost", bridge.events
    # Detected once the state is 0.5 s old: after 0.5 s, before 0.5 s + one 50 ms tick (+ scheduling margin).
    assert 0.5 <= latency <= 0.5 + 0.3, latency
    held = bridge.state().position
    vehicle.drop_link(False)
    assert _wait(lambda: any(e.kind == "link_restored" for e in bridge.events), 2.0)
    # After the link returns the vehicle gets the hold point (where the link died), not the goal.
    count = len(vehicle.setpoints)
    assert _wait(lambda: len(vehicle.setpoints) > count + 3, 2.0)
    _, x, y, z, _ = vehicle.setpoints[-1]
    np.testing.assert_allclose([y, x, -z], held, atol=1e-6)
    assert bridge.state().mode == "holding" and not bridge.send_trajectory([[20.0, 0.0, 1.0, 0.0]])  # geofence


def test_planner_silence_holds(link):
    bridge, vehicle = link
    _fly(bridge, vehicle)
    assert bridge.send_trajectory([[8.0, 4.0, 1.0, 0.0]])
    time.sleep(1.0)  # the planner says nothing for 1 s
    silent = [e for e in bridge.events if e.kind == "planner_silent"]
    assert len(silent) == 1 and bridge.state().hold_reason == "planner_silent"
    trajectory_time = next(e.time for e in bridge.events if e.kind == "trajectory")
    assert 0.5 <= silent[0].time - trajectory_time <= 0.5 + 0.3
    _, x, y, z, _ = vehicle.setpoints[-1]
    assert np.linalg.norm(np.array([y, x]) - [8.0, 4.0]) > 5.0  # holding short of the goal
    stopped = vehicle.position_enu
    time.sleep(0.3)
    assert np.linalg.norm(vehicle.position_enu - stopped) < 0.1


def test_geofence_refuses_and_reports(link):
    bridge, vehicle = link
    _fly(bridge, vehicle)
    assert not bridge.send_trajectory([[2.0, 1.0, 1.0, 0.0], [12.0, 1.0, 1.0, 0.0]])
    event = [e for e in bridge.events if e.kind == "geofence"][-1]
    assert "waypoint 1" in event.message and bridge.state().hold_reason == "geofence"
    time.sleep(0.3)
    ned = np.array([s[1:4] for s in vehicle.setpoints])
    enu = np.stack([ned[:, 1], ned[:, 0], -ned[:, 2]], axis=1)
    assert BridgeConfig(geofence=FENCE).inside(enu).all()
    assert np.linalg.norm(vehicle.position_enu[:2] - [0.5, 0.5]) < 0.05  # never moved
    with pytest.raises(ValueError, match="NaN"):
        bridge.send_trajectory([[np.nan, 0.0, 0.0]])


def test_shortest_path_mission_over_mavlink_reaches_goal(link):
    """Waypoints of a shortest collision-free path on the simulator's occupancy grid, flown over
    MAVLink: the state read back reaches the goal and the flown track keeps clear of obstacles."""
    from vista.sim import make_scene

    bridge, vehicle = link
    scene = make_scene("default", seed=0)
    grid = scene.occupancy()
    start = np.array([0.5, 0.5])
    goal = np.array([2.3, 2.6])
    path = grid.shortest_path(start, goal)
    heading = np.arctan2(np.diff(path[:, 1]), np.diff(path[:, 0]))
    waypoints = np.concatenate([path[1:], np.full((len(path) - 1, 1), 1.0), heading[:, None]], axis=1)
    _fly(bridge, vehicle)
    assert bridge.send_trajectory(waypoints)
    track = []
    deadline = time.monotonic() + 15.0
    while not bridge.state().done and time.monotonic() < deadline:
        state = bridge.advance(0.05)
        track.append(state.position[:2])
    state = bridge.state()
    assert state.done, bridge.events
    assert np.linalg.norm(state.position - [goal[0], goal[1], 1.0]) <= bridge.config.tolerance
    assert np.linalg.norm(vehicle.position_enu - [goal[0], goal[1], 1.0]) <= bridge.config.tolerance + 0.05
    assert scene.clearance(np.array(track)).min() > 0.0


def test_bad_url_and_silent_vehicle():
    with pytest.raises(ValueError, match="url"):
        OffboardBridge("nonsense:xyz")
    with pytest.raises(ValueError, match="rate_hz"):
        BridgeConfig(rate_hz=1.0)
    with pytest.raises(ValueError, match="geofence"):
        BridgeConfig(geofence=[[0, 0, 0], [0, 1, 1]])
    bridge = OffboardBridge(BridgeConfig(url="udpin:127.0.0.1:0", connect_timeout=0.3))
    try:
        began = time.monotonic()
        with pytest.raises(TimeoutError, match="no vehicle state"):
            bridge.connect()
        assert time.monotonic() - began < 2.0
        with pytest.raises(RuntimeError, match="connect"):
            bridge.arm()
    finally:
        bridge.close()


def test_udpout_bridge_connects_to_a_listening_vehicle():
    """The other direction: the vehicle listens (udpin) and the bridge sends to it (udpout); the
    vehicle learns the bridge's address from the bridge's first heartbeat."""
    vehicle = FakeVehicle("udpin:127.0.0.1:0", start=(1.0, 2.0, 0.0), yaw=0.5).start()
    port = vehicle._conn.port.getsockname()[1]
    bridge = OffboardBridge(BridgeConfig(url=f"udpout:127.0.0.1:{port}", connect_timeout=5.0))
    try:
        state = bridge.connect()
        np.testing.assert_allclose(state.position, [1.0, 2.0, 0.0], atol=1e-6)
        assert state.yaw == pytest.approx(0.5, abs=1e-6)
    finally:
        bridge.close()
        vehicle.stop()
