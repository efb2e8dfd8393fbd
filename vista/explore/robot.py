"""The robot side of an episode: what the loop asks of a robot, and the simulated one.

    robot = SimRobot(robot_for(scene), scene.start_state, scene=scene, config=RobotConfig())
    robot.send_trajectory(plan.states)     # [K, 3] (x, y, yaw) waypoints, replacing the old ones
    state = robot.advance(0.1)             # 0.1 s of simulated time
    state.planar, state.time, state.collisions

The episode talks to a robot only through `EpisodeRobot` (state, send_trajectory, hold,
advance), the same four calls as `vista.robot.RobotInterface` (issue 13: simulated robot, PX4
over MAVLink, Spot), so any of those drives an episode. `SimRobot` is the in-process
implementation: vista.sim's RobotModel tracked by a PathFollower in simulated time, a step whose
end state would collide with the scene refused (the robot keeps its position and only turns) and
counted in `collisions`; the episode ends at the first one (a failure).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import torch

from vista.explore.config import RobotConfig
from vista.sim.robot import PathFollower, RobotModel

__all__ = ["EpisodeRobot", "RobotState", "SimRobot"]


@dataclass(frozen=True)
class RobotState:
    """The robot as last measured: time on its clock (s), position [3] (m), yaw (rad), whether the
    last waypoint was reached, and the count of refused (colliding) steps."""

    time: float
    position: np.ndarray
    yaw: float
    done: bool = False
    collisions: int = 0
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def planar(self) -> np.ndarray:
        """The planning state s = [x, y, psi]."""
        return np.array([self.position[0], self.position[1], self.yaw], dtype=np.float64)


@runtime_checkable
class EpisodeRobot(Protocol):
    """What the episode loop calls (the RobotInterface of vista.robot)."""

    def state(self) -> RobotState: ...

    def send_trajectory(self, waypoints) -> bool: ...

    def hold(self) -> None: ...

    def advance(self, dt: float) -> RobotState: ...


def _waypoints(waypoints) -> np.ndarray:
    if hasattr(waypoints, "detach"):
        waypoints = waypoints.detach().cpu().numpy()
    array = np.asarray(waypoints, dtype=np.float64)
    if array.ndim != 2 or array.shape[0] == 0 or array.shape[1] not in (3, 6):
        raise ValueError(f"waypoints: expected shape [K > 0, 3] (x, y, yaw) or [K, 6] poses, got {list(array.shape)}")
    if not np.isfinite(array).all():
        raise ValueError("waypoints: contains NaN or infinite values")
    return array if array.shape[1] == 3 else array[:, [0, 1, 5]]


class SimRobot:
    """RobotModel + PathFollower with collision checks, in simulated time (module docstring).

    Args:
        model: limits and camera mount (vista.sim.RobotModel, e.g. `robot_for(scene)`).
        start: initial state [3] (x, y, psi).
        scene: the vista.sim Scene whose obstacles it collides with, or None.
        config: integration step and follower gains.
    """

    clock = "sim"

    def __init__(self, model: RobotModel, start, scene=None, config: RobotConfig | None = None):
        if not isinstance(model, RobotModel):
            raise ValueError(f"model: expected a vista.sim.RobotModel, got {type(model).__name__}")
        self.model, self.scene = model, scene
        self.config = config or RobotConfig()
        start = torch.as_tensor(np.asarray(start.numpy() if hasattr(start, "numpy") else start, dtype=np.float64))
        if start.shape != (3,) or not bool(torch.isfinite(start).all()):
            raise ValueError(f"start: expected a finite state [3] (x, y, psi), got {start.tolist()}")
        if scene is not None and bool(model.collides(scene, start)):
            raise ValueError(f"start: state {start.tolist()} collides with the scene (robot radius {model.radius} m, "
                             f"clearance {float(scene.clearance(start[None, :2].numpy())[0]):.3f} m)")
        self._s = start
        self._time = 0.0
        self._velocity = np.zeros(3)
        self._follower: PathFollower | None = None
        self._done = False
        self.collisions = 0

    def state(self) -> RobotState:
        s = self._s.numpy()
        return RobotState(time=self._time, position=np.array([s[0], s[1], 0.0]), yaw=float(s[2]), done=self._done,
                          collisions=self.collisions, velocity=self._velocity.copy())

    def send_trajectory(self, waypoints) -> bool:
        c = self.config
        self._follower = PathFollower(self.model, torch.as_tensor(_waypoints(waypoints)), tolerance=c.tolerance,
                                      gain=c.gain, yaw_gain=c.yaw_gain, yaw_tolerance=c.yaw_tolerance)
        self._done = False
        return True

    def hold(self) -> None:
        self._follower = None
        self._velocity = np.zeros(3)

    def advance(self, dt: float) -> RobotState:
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"dt: expected a finite number of seconds >= 0, got {dt!r}")
        if dt == 0:
            return self.state()
        steps = max(1, math.ceil(dt / self.config.step - 1e-9))
        h = dt / steps
        for _ in range(steps):  # the integration of one control period, a few steps
            self._time += h
            if self._follower is None:
                continue
            u = self._follower.control(self._s)
            if self._follower.done:
                self._follower, self._done = None, True
                self._velocity = np.zeros(3)
                continue
            nxt = self.model.step(self._s, u, h)
            if self.scene is not None and bool(self.model.collides(self.scene, nxt)):
                self.collisions += 1
                nxt = torch.cat([self._s[:2], nxt[2:]])
            self._velocity = np.array([float(nxt[0] - self._s[0]) / h, float(nxt[1] - self._s[1]) / h, 0.0])
            self._s = nxt
        return self.state()
