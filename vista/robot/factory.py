"""Build the configured robot (configs/robot/*.yaml) for an episode loop.

    robot = make_robot(cfg.robot, scene=scene, height=model.camera_height)  # cfg.robot.name: sim | mavlink | spot
    with robot:
        ...

`cfg` is `name` plus the fields of that robot's config dataclass (`ROBOT_CONFIGS`), which
configs/robot/<name>.yaml starts from (schema/robot_<name>) and `vista.config.to_config`
checks, naming the key (`robot.bridge.rate_hz: ...`):

- sim (SimRobotConfig): SimulatedRobot at the scene's start state with the scene's RobotModel
  and collisions.
- mavlink (MavlinkRobotConfig): an OffboardBridge; with `fake_vehicle: true` a FakeVehicle starts
  on loopback at the start state (on the ground) and is closed with the robot; with `arm: true`
  the bridge switches to OFFBOARD, arms and climbs to `height` above the start before returning.
  `bridge.altitude: null` flies at `height`; `bridge.geofence: null` is the scene's bounds (grown
  by 0.5 m) when a scene is given.
- spot (SpotRobotConfig): SpotAdapter over SimulatedSpotClient at the start state, or over
  BosdynSpotClient around a prepared bosdyn Robot passed as `spot_robot`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from omegaconf import DictConfig, OmegaConf

from vista.config import ConfigError, to_config
from vista.robot.fake_vehicle import FakeVehicle, FakeVehicleConfig
from vista.robot.interface import RobotInterface
from vista.robot.px4 import BridgeConfig, OffboardBridge
from vista.robot.sim_robot import SimRobotConfig, SimulatedRobot
from vista.robot.spot import BosdynSpotClient, SimulatedSpotClient, SimulatedSpotConfig, SpotAdapter, SpotConfig


@dataclass(frozen=True)
class MavlinkRobotConfig:
    """configs/robot/mavlink.yaml: the PX4 offboard bridge and, with `fake_vehicle`, the fake vehicle.

    Attributes:
        fake_vehicle: start a FakeVehicle on loopback (else connect to `bridge.url`).
        arm: arm, switch to OFFBOARD and take off to the flying height on start.
        takeoff_timeout: seconds to reach the flying height.
        bridge: the OffboardBridge's settings; vehicle: the FakeVehicle's.
    """

    fake_vehicle: bool = True
    arm: bool = False
    takeoff_timeout: float = 20.0
    bridge: BridgeConfig = field(default_factory=BridgeConfig)
    vehicle: FakeVehicleConfig = field(default_factory=FakeVehicleConfig)


@dataclass(frozen=True)
class SpotRobotConfig(SpotConfig):
    """configs/robot/spot.yaml: the SpotAdapter's settings (SpotConfig's fields), its `client`
    ("simulated" or "bosdyn") and the simulated client's settings (`simulated`)."""

    client: Literal["simulated", "bosdyn"] = "simulated"
    simulated: SimulatedSpotConfig = field(default_factory=SimulatedSpotConfig)


# robot.name -> the config dataclass of the rest of configs/robot/<name>.yaml
ROBOT_CONFIGS = {"sim": SimRobotConfig, "mavlink": MavlinkRobotConfig, "spot": SpotRobotConfig}
ROBOTS = tuple(ROBOT_CONFIGS)


def _plain(cfg) -> dict:
    return OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)


def make_robot(cfg, *, scene=None, start=None, height: float | None = None, model=None, spot_robot=None) -> RobotInterface:
    """The robot of `cfg` (a configs/robot mapping) at `start` [3] (x, y, yaw; default the
    scene's start state). `height`: flying / camera height for robots that need one (default
    the model's camera height). `model`: the RobotModel (default robot_for(scene))."""
    cfg = _plain(cfg)
    name = cfg.pop("name", None)
    if name not in ROBOTS:
        raise ConfigError(f"robot.name: expected one of {list(ROBOTS)}, got {name!r}")
    config = to_config(ROBOT_CONFIGS[name], cfg, "robot")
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
        from vista.sim.robot import RobotModel

        return SimulatedRobot(model or RobotModel(), start, scene, config)
    if name == "mavlink":
        return _mavlink(config, scene, start, float(height))
    if config.client == "simulated":
        client = SimulatedSpotClient(start, config.simulated)
    else:
        if spot_robot is None:
            raise ValueError("robot.client=bosdyn: pass a prepared bosdyn Robot as make_robot(..., spot_robot=robot) "
                             "(authenticated, time-synced, lease held, powered on and standing)")
        client = BosdynSpotClient(spot_robot)
    return SpotAdapter(client, config)


def _mavlink(config: MavlinkRobotConfig, scene, start: np.ndarray, height: float) -> RobotInterface:
    bridge_cfg = config.bridge
    if bridge_cfg.altitude is None:
        bridge_cfg = dataclasses.replace(bridge_cfg, altitude=height)
    if bridge_cfg.geofence is None and scene is not None:
        lower, upper = (np.asarray(b, dtype=np.float64) for b in scene.bounds)
        bridge_cfg = dataclasses.replace(bridge_cfg, geofence=[(lower - 0.5).tolist(), (upper + 0.5).tolist()])
    bridge = OffboardBridge(bridge_cfg)
    try:
        if config.fake_vehicle:
            port = bridge.local_port
            if port is None or not bridge.config.url.startswith("udpin:"):
                raise ValueError(f"robot.bridge.url: the fake vehicle needs a udpin: URL, got {bridge.config.url!r}")
            vehicle = FakeVehicle(f"udpout:127.0.0.1:{port}", start=(start[0], start[1], 0.0), yaw=float(start[2]),
                                  config=config.vehicle).start()
            bridge.on_close(vehicle.stop)
            bridge.fake_vehicle = vehicle
        bridge.connect()
        if config.arm:
            bridge.start_offboard()
            bridge.arm()
            here = bridge.state()
            bridge.send_trajectory([[here.position[0], here.position[1], height, here.yaw]])
            deadline = time.monotonic() + config.takeoff_timeout
            while not bridge.state().done:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"mavlink: the vehicle did not reach {height} m within {config.takeoff_timeout} s")
                bridge.advance(0.05)
    except BaseException:
        bridge.close()
        raise
    return bridge
