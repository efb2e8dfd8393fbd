"""Robot I/O without ROS: one RobotInterface (simulated robot, PX4 over MAVLink, Spot-style
adapter) and ROS 2 bags in MCAP (read into the online map, write the simulator's runs).

- `make_robot(cfg.robot, scene=..., height=...)` -> RobotInterface: `state()`,
  `send_trajectory(waypoints)`, `hold()`, `advance(dt)` (vista.robot.interface).
- `SimulatedRobot` + `SimRobotConfig`, `OffboardBridge` + `BridgeConfig` (PX4 offboard),
  `FakeVehicle` (the vehicle side, for tests), `SpotAdapter` + `SpotConfig` with
  `SimulatedSpotClient` (+ `SimulatedSpotConfig`) / `BosdynSpotClient`.
- `BagReader` / `read_bag` (PosedFrames streamed from an MCAP bag), `BagWriter` / `write_bag`,
  `BagTopics`, `BagError` / `BagReadError`.
See docs/robot.md.
"""

from vista.robot.bag import BagError, BagReadError, BagReader, BagReport, BagTopics, BagWriter, read_bag, write_bag
from vista.robot.factory import make_robot
from vista.robot.interface import RobotEvent, RobotInterface, RobotState, check_waypoints
from vista.robot.px4 import BridgeConfig, OffboardBridge
from vista.robot.sim_robot import SimRobotConfig, SimulatedRobot
from vista.robot.spot import BosdynSpotClient, SimulatedSpotClient, SimulatedSpotConfig, SpotAdapter, SpotClient, SpotConfig

__all__ = [
    "BagError",
    "BagReadError",
    "BagReader",
    "BagReport",
    "BagTopics",
    "BagWriter",
    "BosdynSpotClient",
    "BridgeConfig",
    "OffboardBridge",
    "RobotEvent",
    "RobotInterface",
    "RobotState",
    "SimRobotConfig",
    "SimulatedRobot",
    "SimulatedSpotClient",
    "SimulatedSpotConfig",
    "SpotAdapter",
    "SpotClient",
    "SpotConfig",
    "check_waypoints",
    "make_robot",
    "read_bag",
    "write_bag",
]
