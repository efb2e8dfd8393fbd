"""The simulated robot behind the RobotInterface: vista.sim's RobotModel driven by a PathFollower.

    robot = SimulatedRobot(robot_for(scene), scene.start_state, scene=scene)   # SimRobotConfig() settings
    robot.send_trajectory(waypoints)      # [K, 3] (x, y, yaw) ...
    state = robot.advance(0.5)            # 0.5 s of simulated time, in steps of at most `step`

Simulated time: `advance(dt)` integrates exactly dt seconds in ceil(dt / step) equal steps; the
clock never moves otherwise (`clock == "sim"`). With a scene, a step whose end state collides
(disc robot against the obstacle footprints, RobotModel.collides) is refused: the robot keeps
its position and only turns, the refusal is counted in `state().collisions`, and the start of
each contact is a "collision" event (the explore episode counts a collision as a failure).
The base is on the floor (z = 0): waypoint z values are ignored.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import torch

from vista.config import to_config

from vista.robot.interface import RobotInterface, RobotState, check_dt
from vista.sim.robot import PathFollower, RobotModel


@dataclass(frozen=True)
class SimRobotConfig:
    """Settings of the simulated robot (configs/robot/sim.yaml starts from these).

    Attributes:
        step: longest integration step inside advance(dt), seconds.
        tolerance: waypoint switching distance, metres (the PathFollower's).
        gain, yaw_gain: position and heading gains, 1/s (saturated by the model's limits).
        yaw_tolerance: final heading reached within this, radians.
    """

    step: float = 0.05
    tolerance: float = 0.1
    gain: float = 2.0
    yaw_gain: float = 2.0
    yaw_tolerance: float = 0.05

    def __post_init__(self) -> None:
        if not (self.step > 0 and math.isfinite(self.step)):
            raise ValueError(f"step: expected a positive number of seconds, got {self.step!r}")


class SimulatedRobot(RobotInterface):
    """RobotModel + PathFollower with collision checks (see the module docstring).

    Args:
        model: limits and camera mount (vista.sim.robot.RobotModel; `robot_for(scene)`).
        start: initial state [3] (x, y, psi).
        scene: a vista.sim Scene for collision checks, or None (no obstacles).
        config: a SimRobotConfig, a mapping of its fields, or None (its defaults).
    """

    clock = "sim"
    default_height = 0.0

    def __init__(self, model: RobotModel, start, scene=None, config: SimRobotConfig | Mapping | None = None):
        super().__init__()
        config = to_config(SimRobotConfig, config)
        if not isinstance(model, RobotModel):
            raise ValueError(f"model: expected a vista.sim.RobotModel, got {type(model).__name__}")
        start = torch.as_tensor(np.asarray(start, dtype=np.float64)).reshape(-1)
        if start.shape != (3,) or not bool(torch.isfinite(start).all()):
            raise ValueError(f"start: expected a finite state [3] (x, y, psi), got {start.tolist()}")
        self.model, self.scene, self.config, self.step = model, scene, config, float(config.step)
        self._follower_options = dict(tolerance=config.tolerance, gain=config.gain, yaw_gain=config.yaw_gain,
                                      yaw_tolerance=config.yaw_tolerance)
        if scene is not None and bool(model.collides(scene, start)):
            raise ValueError(f"start: state {start.tolist()} collides with the scene (robot radius {model.radius} m)")
        self._s = start
        self._velocity = np.zeros(3)
        self._time = 0.0
        self._follower: PathFollower | None = None
        self._hold_reason: str | None = "start"
        self._done = False
        self.collisions = 0
        self._in_contact = False

    def state(self) -> RobotState:
        s = self._s.numpy()
        return RobotState(time=self._time, position=np.array([s[0], s[1], 0.0]), yaw=float(s[2]),
                          velocity=self._velocity.copy(), mode="holding" if self._hold_reason else "tracking",
                          hold_reason=self._hold_reason, done=self._done, collisions=self.collisions)

    def _send(self, waypoints: np.ndarray) -> bool:
        self._follower = PathFollower(self.model, waypoints[:, [0, 1, 3]], **self._follower_options)
        self._hold_reason, self._done = None, False
        self._event(self._time, "trajectory", f"{len(waypoints)} waypoints to {np.round(waypoints[-1, :2], 3).tolist()}")
        return True

    def hold(self) -> None:
        self._follower = None
        self._velocity = np.zeros(3)
        if self._hold_reason != "commanded":
            self._event(self._time, "hold", "commanded")
        self._hold_reason = "commanded"

    def advance(self, dt: float) -> RobotState:
        dt = check_dt(dt)
        if dt == 0:
            return self.state()
        steps = max(1, math.ceil(dt / self.step - 1e-9))
        h = dt / steps
        for _ in range(steps):
            self._time += h
            if self._follower is None:
                continue
            u = self._follower.control(self._s)
            if self._follower.done:
                self._follower = None
                self._velocity = np.zeros(3)
                self._done, self._hold_reason = True, "goal_reached"
                self._event(self._time, "goal_reached", f"at {np.round(self._s.numpy(), 3).tolist()}")
                continue
            nxt = self.model.step(self._s, u, h)
            if self.scene is not None and bool(self.model.collides(self.scene, nxt)):
                self.collisions += 1
                if not self._in_contact:
                    self._event(self._time, "collision", f"step to {np.round(nxt.numpy()[:2], 3).tolist()} refused")
                self._in_contact = True
                nxt = torch.cat([self._s[:2], nxt[2:]])
            else:
                self._in_contact = False
            self._velocity = np.array([float(nxt[0] - self._s[0]) / h, float(nxt[1] - self._s[1]) / h, 0.0])
            self._s = nxt
        return self.state()
