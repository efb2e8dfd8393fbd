"""One robot interface for the episode loop: state, send a trajectory, hold, let time pass.

    robot = make_robot(cfg.robot, scene=scene)        # vista.robot.factory; sim | mavlink | spot
    with robot:
        robot.send_trajectory(plan_xy_yaw)            # [K, 3] (x, y, yaw), [K, 4] (x, y, z, yaw) or [K, 6] poses
        while not robot.state().done:
            state = robot.advance(0.1)                # 0.1 s pass on the robot's clock
        robot.hold()

Decisions:
- Time. Every robot has a clock: `clock == "sim"` (SimulatedRobot, a simulated Spot client)
  advances only inside `advance(dt)`, by exactly dt, so an episode's results do not depend on the
  machine's speed; `clock == "wall"` (the MAVLink bridge, the Spot adapter on a real robot) runs
  in real time: `advance(dt)` sleeps dt while the link keeps streaming, and time also passes
  while the caller computes, as on a real robot. An episode reads its time from
  `state().time` (seconds since the robot started), never from summing dt.
- Trajectories are waypoints visited in order in the world frame (ENU, z up): [K, 3] rows
  (x, y, yaw) are the planning state s, z being the robot's own height (`default_height`);
  [K, 4] rows (x, y, z, yaw); [K, 6] rows are robot poses (x, y, z, roll, pitch, yaw) of
  which x, y, z, yaw are used. A new trajectory replaces the old one. `send_trajectory`
  returns False when a safety check refuses it (geofence): the robot then holds, and the
  refusal is in `events`. Malformed waypoints (NaN, wrong shape) raise ValueError.
- `hold()` stops where the robot is. `state().done` is True once the last waypoint (position
  within the robot's tolerance and, for given yaws, heading) is reached; the robot then holds
  there.
- Every transition (trajectory accepted, goal reached, hold and why, failsafes, collisions) is
  logged and appended to `events` as a `RobotEvent`.
"""

from __future__ import annotations

import abc
import logging
import math
import threading
from dataclasses import dataclass, field

import numpy as np

log = logging.getLogger(__name__)

CLOCKS = ("sim", "wall")
HOLD_REASONS = ("start", "commanded", "goal_reached", "link_lost", "planner_silent", "geofence")


@dataclass(frozen=True)
class RobotState:
    """The robot as last measured.

    Attributes:
        time: seconds on the robot's clock since it started (see the module docstring).
        position: [3] world ENU metres (base frame origin; a drone's body, a ground robot's
            footprint centre).
        yaw: heading, radians counter-clockwise from world +x.
        roll, pitch: radians (body FLU, R = Rz Ry Rx as vista.geometry; positive pitch = nose down).
        velocity: [3] world-frame m/s.
        mode: "tracking" (following a trajectory) or "holding".
        hold_reason: why it holds (one of HOLD_REASONS), None while tracking.
        done: the last waypoint of the current trajectory was reached.
        age: seconds since the measurement (0 for simulated robots).
        collisions: steps refused because they would collide (simulated robot), else 0.
    """

    time: float
    position: np.ndarray
    yaw: float
    roll: float = 0.0
    pitch: float = 0.0
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    mode: str = "holding"
    hold_reason: str | None = "start"
    done: bool = False
    age: float = 0.0
    collisions: int = 0

    @property
    def planar(self) -> np.ndarray:
        """The planning state s = [x, y, psi]."""
        return np.array([self.position[0], self.position[1], self.yaw])

    @property
    def pose6(self) -> np.ndarray:
        """(x, y, z, roll, pitch, yaw) of the base."""
        return np.array([*self.position, self.roll, self.pitch, self.yaw], dtype=np.float64)


@dataclass(frozen=True)
class RobotEvent:
    """One transition: `kind` (e.g. "trajectory", "goal_reached", "hold", "link_lost",
    "link_restored", "planner_silent", "geofence", "collision", "armed", "offboard"), the
    robot-clock time and a human-readable message."""

    time: float
    kind: str
    message: str


def wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def check_waypoints(waypoints, default_height: float, name: str = "waypoints") -> np.ndarray:
    """Waypoints as [K, 4] float64 (x, y, z, yaw) world ENU; see the module docstring for the
    accepted layouts. Raises ValueError naming `name` for anything else."""
    if hasattr(waypoints, "detach"):
        waypoints = waypoints.detach().cpu().numpy()
    try:
        array = np.asarray(waypoints, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name}: expected a numeric array [K, 3 | 4 | 6], got {type(waypoints).__name__}") from error
    if array.ndim != 2 or array.shape[0] == 0 or array.shape[1] not in (3, 4, 6):
        raise ValueError(f"{name}: expected shape [K > 0, 3] (x, y, yaw), [K, 4] (x, y, z, yaw) or [K, 6] "
                         f"(x, y, z, roll, pitch, yaw), got {list(array.shape)}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name}: contains NaN or infinite values")
    if array.shape[1] == 3:
        return np.stack([array[:, 0], array[:, 1], np.full(len(array), float(default_height)), array[:, 2]], axis=1)
    if array.shape[1] == 4:
        return array.copy()
    return array[:, [0, 1, 2, 5]].copy()


class RobotInterface(abc.ABC):
    """What the episode loop talks to (see the module docstring).

    Subclasses implement `state`, `_send`, `hold` and `advance`, and set `clock`,
    `default_height`.
    """

    clock: str = "sim"
    default_height: float = 0.0

    def __init__(self) -> None:
        self.events: list[RobotEvent] = []
        self._events_lock = threading.Lock()
        self._closers: list = []
        self._closed = False

    # -- the interface ----------------------------------------------------------------------------

    @abc.abstractmethod
    def state(self) -> RobotState:
        """The latest measured state."""

    def send_trajectory(self, waypoints) -> bool:
        """Follow `waypoints` (see the module docstring); False when refused (then holding)."""
        return self._send(check_waypoints(waypoints, self.default_height))

    @abc.abstractmethod
    def _send(self, waypoints: np.ndarray) -> bool:
        """Follow validated waypoints [K, 4] (x, y, z, yaw)."""

    @abc.abstractmethod
    def hold(self) -> None:
        """Stop and keep the current position and heading."""

    @abc.abstractmethod
    def advance(self, dt: float) -> RobotState:
        """Let dt seconds pass on the robot's clock; returns the state afterwards."""

    # -- shared machinery -----------------------------------------------------------------------

    def pop_events(self) -> list[RobotEvent]:
        """The events since the last call (all of them stay in `events`)."""
        with self._events_lock:
            start = getattr(self, "_popped", 0)
            self._popped = len(self.events)
            return self.events[start:]

    def _event(self, time: float, kind: str, message: str, level: int = logging.INFO) -> None:
        with self._events_lock:
            self.events.append(RobotEvent(float(time), kind, message))
        log.log(level, "%s t=%.3f s: %s: %s", type(self).__name__, time, kind, message)

    def on_close(self, callback) -> None:
        """Call `callback()` when the robot is closed (e.g. stop a fake vehicle it talks to)."""
        self._closers.append(callback)

    def close(self) -> None:
        """Release the robot (links, threads); safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._shutdown()
        for callback in reversed(self._closers):
            callback()

    def _shutdown(self) -> None:
        """Subclass hook for close()."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def check_dt(dt: float) -> float:
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (dt >= 0 and math.isfinite(dt)):
        raise ValueError(f"dt: expected a finite number of seconds >= 0, got {dt!r}")
    return float(dt)
