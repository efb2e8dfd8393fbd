"""Build the configured robot (configs/robot/*.yaml) for an episode loop.

    robot = make_robot(cfg.robot, scene=scene, height=model.camera_height)  # cfg.robot.name: sim | mavlink | spot
    with robot:
        ...

- sim: SimulatedRobot at the scene's start state with the scene's RobotModel and collisions.
- mavlink: an OffboardBridge; with `fake_vehicle: true` a FakeVehicle starts on loopback at the
  start state (on the ground) and is closed with the robot; with `arm: true` the bridge switches
  to OFFBOARD, arms and climbs to `height` above the start before returning. The geofence
  defaults to the scene's bounds (grown by 0.5 m) when a scene is given.
- spot: SpotAdapter over SimulatedSpotClient at the start state, or over BosdynSpotClient
  around a prepared bosdyn Robot passed as `spot_robot`.
"""

from __future__ import annotations

import time

import numpy as np
from omegaconf import DictConfig, OmegaConf

from vista.robot.interface import RobotInterface

ROBOTS = ("sim", "mavlink", "spot")


def _plain(cfg) -> dict:
    return OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)


def make_robot(cfg, *, scene=None, start=None, height: float | None = None, model=None, spot_robot=None) -> RobotInterface:
    """The robot of `cfg` (a configs/robot mapping) at `start` [3] (x, y, yaw; default the
    scene's start state). `height`: flying / camera height for robots that need one (default
    the model's camera height). `model`: the RobotModel (default robot_for(scene))."""
    cfg = _plain(cfg)
    name = cfg.pop("name", None)
    if name not in ROBOTS:
        raise ValueError(f"robot.name: expected one of {list(ROBOTS)}, got {name!r}")
    if start is None:
        if scene is None:
            raise ValueError("start: give a start state (x, y, yaw) or a scene")
        start = scene.start_state
    start = np.asarray(start.numpy() if hasattr(start, "numpy") else start, dtype=np.float64).reshape(-1)
    if start.shape != (3,) or not np.isfinite(start).all():
        raise ValueError(f"start: expected a finite (x, y, yaw), got {start.tolist()}")
    if model is None and scene is not None:
        from vista.sim.capture import robot_for

        model = robot_for(scene)
    if height is None:
        height = model.camera_height if model is not None else 1.0
    if name == "sim":
        from vista.robot.sim_robot import SimulatedRobot
        from vista.sim.robot import RobotModel

        return SimulatedRobot(model or RobotModel(), start, scene, **cfg)
    if name == "mavlink":
        return _mavlink(cfg, scene, start, float(height))
    from vista.robot.spot import BosdynSpotClient, SimulatedSpotClient, SpotAdapter

    client_name = cfg.pop("client", "simulated")
    simulated = cfg.pop("simulated", {}) or {}
    if client_name == "simulated":
        client = SimulatedSpotClient(start, **simulated)
    elif client_name == "bosdyn":
        if spot_robot is None:
            raise ValueError("robot.client=bosdyn: pass a prepared bosdyn Robot as make_robot(..., spot_robot=robot) "
                             "(authenticated, time-synced, lease held, powered on and standing)")
        client = BosdynSpotClient(spot_robot)
    else:
        raise ValueError(f"robot.client: expected 'simulated' or 'bosdyn', got {client_name!r}")
    return SpotAdapter(client, **cfg)


def _mavlink(cfg: dict, scene, start: np.ndarray, height: float) -> RobotInterface:
    from vista.config import to_config
    from vista.robot.px4 import BridgeConfig, OffboardBridge

    bridge_cfg = dict(cfg.get("bridge") or {})
    if bridge_cfg.get("altitude") is None:
        bridge_cfg["altitude"] = height
    if bridge_cfg.get("geofence") is None and scene is not None:
        lower, upper = (np.asarray(b, dtype=np.float64) for b in scene.bounds)
        bridge_cfg["geofence"] = [(lower - 0.5).tolist(), (upper + 0.5).tolist()]
    bridge = OffboardBridge(to_config(BridgeConfig, bridge_cfg, "robot.bridge"))
    try:
        if cfg.get("fake_vehicle", True):
            from vista.robot.fake_vehicle import FakeVehicle

            port = bridge.local_port
            if port is None or not bridge.config.url.startswith("udpin:"):
                raise ValueError(f"robot.bridge.url: the fake vehicle needs a udpin: URL, got {bridge.config.url!r}")
            vehicle = FakeVehicle(f"udpout:127.0.0.1:{port}", start=(start[0], start[1], 0.0), yaw=float(start[2]),
                                  **(cfg.get("vehicle") or {})).start()
            bridge.on_close(vehicle.stop)
            bridge.fake_vehicle = vehicle
        bridge.connect()
        if cfg.get("arm", False):
            bridge.start_offboard()
            bridge.arm()
            here = bridge.state()
            bridge.send_trajectory([[here.position[0], here.position[1], height, here.yaw]])
            deadline = time.monotonic() + float(cfg.get("takeoff_timeout", 20.0))
            while not bridge.state().done:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"mavlink: the vehicle did not reach {height} m within {cfg.get('takeoff_timeout')} s")
                bridge.advance(0.05)
    except BaseException:
        bridge.close()
        raise
    return bridge
