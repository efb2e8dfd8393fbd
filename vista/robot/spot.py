"""A Spot-style waypoint adapter behind the RobotInterface.

    adapter = SpotAdapter(SimulatedSpotClient(start=(0, 0, 0)))          # tests, episodes
    adapter = SpotAdapter(BosdynSpotClient(robot))                       # a real Spot (pip install vista[spot])
    adapter.send_trajectory([[1, 0, 0], [2, 1, 1.57]])                   # (x, y, yaw) in Spot's odom frame
    adapter.advance(0.5)

Spot walks SE2 trajectories: points (x, y, heading) with a time from a reference time, in a
world frame (its kinematic "odom" frame: z up, right-handed, so it is the project's world with
no axis change). The adapter turns waypoints into such a trajectory, timing every leg with
the same rule as the simulator's capture, max(distance / max_speed, turn / max_yaw_rate),
and sends it with an end time of the trajectory's duration plus `end_slack` seconds (Spot's own
failsafe: a command stops at its end time). `hold()` sends Spot's stop command. The state is
the body pose in odom (yaw from the body's quaternion; roll and pitch as measured).

The client does the talking (`SpotClient` protocol): `SimulatedSpotClient` integrates the
commanded trajectory on a simulated clock (clock "sim": `sleep` advances it), so tests and
episodes run fast and reproducibly; `BosdynSpotClient` wraps Boston Dynamics' SDK (the optional
`spot` extra, never installed by default) around an authenticated, time-synced robot whose
lease the caller holds and that is powered on and standing; it is not tested here (no SDK, no
robot).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from vista.config import to_config
from vista.robot.interface import RobotInterface, RobotState, check_dt, wrap


class SpotClient(Protocol):
    clock: str

    def now(self) -> float:
        """Seconds on the robot's clock."""

    def sleep(self, seconds: float) -> None:
        """Let `seconds` pass on that clock."""

    def body_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position [3], quaternion [4] (w, x, y, z)) of the body in odom."""

    def send_se2_trajectory(self, points: np.ndarray, times: np.ndarray, end_time: float) -> None:
        """Walk points [K, 3] (x, y, heading) in odom, reaching point k at now() + times[k];
        the command expires at end_time (robot clock)."""

    def stop(self) -> None:
        """Stop where the robot is."""


def yaw_roll_pitch(quaternion_wxyz) -> tuple[float, float, float]:
    """(yaw, roll, pitch) with R = Rz(yaw) Ry(pitch) Rx(roll) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(quaternion_wxyz, dtype=np.float64) / np.linalg.norm(quaternion_wxyz)
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    return yaw, roll, pitch


def leg_times(start: np.ndarray, points: np.ndarray, max_speed: float, max_yaw_rate: float) -> np.ndarray:
    """Arrival times [K] at points [K, 3] (x, y, heading) from start [3]: each leg takes
    max(distance / max_speed, |turn| / max_yaw_rate)."""
    path = np.concatenate([start[None], points], axis=0)
    distance = np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1)
    turn = np.abs((np.diff(path[:, 2]) + math.pi) % (2 * math.pi) - math.pi)
    return np.cumsum(np.maximum(distance / max_speed, turn / max_yaw_rate))


@dataclass(frozen=True)
class SpotConfig:
    """Settings of the Spot adapter (configs/robot/spot.yaml starts from these).

    Attributes:
        max_speed, max_yaw_rate: used to time the trajectory (m/s, rad/s; below Spot's limits).
        tolerance, yaw_tolerance: goal reached within these (metres, radians).
        end_slack: seconds added to the trajectory's duration for its end time.
    """

    max_speed: float = 0.5
    max_yaw_rate: float = 0.8
    tolerance: float = 0.1
    yaw_tolerance: float = 0.1
    end_slack: float = 3.0

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_yaw_rate", "tolerance", "yaw_tolerance", "end_slack"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name}: expected a positive number, got {value!r}")


@dataclass(frozen=True)
class SimulatedSpotConfig:
    """Settings of SimulatedSpotClient: speed `max_speed` (m/s), yaw rate `max_yaw_rate` (rad/s),
    proportional `gain` (1/s), integration `step` (s) and the body's `height` above the floor (m)."""

    max_speed: float = 1.6
    max_yaw_rate: float = 1.5
    gain: float = 3.0
    step: float = 0.02
    height: float = 0.5

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_yaw_rate", "gain", "step"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name}: expected a positive number, got {value!r}")


class SpotAdapter(RobotInterface):
    """RobotInterface over a SpotClient (see the module docstring).

    Args:
        client: a SpotClient.
        config: a SpotConfig, a mapping of its fields, or None (its defaults).
    """

    default_height = 0.0

    def __init__(self, client: SpotClient, config: SpotConfig | Mapping | None = None):
        super().__init__()
        config = to_config(SpotConfig, config)
        self.client = client
        self.clock = getattr(client, "clock", "wall")
        self.config = config
        self.max_speed, self.max_yaw_rate = float(config.max_speed), float(config.max_yaw_rate)
        self.tolerance, self.yaw_tolerance = float(config.tolerance), float(config.yaw_tolerance)
        self.end_slack = float(config.end_slack)
        self._start = client.now()
        self._goal: np.ndarray | None = None
        self._hold_reason: str | None = "start"
        self._done = False
        self._last: tuple[float, np.ndarray] | None = None

    def _pose(self) -> tuple[np.ndarray, float, float, float]:
        position, quaternion = self.client.body_pose()
        yaw, roll, pitch = yaw_roll_pitch(quaternion)
        return np.asarray(position, dtype=np.float64), yaw, roll, pitch

    def state(self) -> RobotState:
        now = self.client.now() - self._start
        position, yaw, roll, pitch = self._pose()
        velocity = np.zeros(3)
        if self._last is not None and now > self._last[0]:
            velocity = (position - self._last[1]) / (now - self._last[0])
        self._last = (now, position)
        if self._goal is not None and not self._done:
            if np.linalg.norm(position[:2] - self._goal[:2]) <= self.tolerance and abs(wrap(yaw - self._goal[3])) <= self.yaw_tolerance:
                self._done, self._hold_reason = True, "goal_reached"
                self._event(now, "goal_reached", f"at {np.round(position, 3).tolist()}")
        return RobotState(time=now, position=position, yaw=yaw, roll=roll, pitch=pitch, velocity=velocity,
                          mode="holding" if self._hold_reason else "tracking", hold_reason=self._hold_reason, done=self._done)

    def _send(self, waypoints: np.ndarray) -> bool:
        position, yaw, _, _ = self._pose()
        points = waypoints[:, [0, 1, 3]]
        times = leg_times(np.array([position[0], position[1], yaw]), points, self.max_speed, self.max_yaw_rate)
        now = self.client.now()
        self.client.send_se2_trajectory(points, times, now + float(times[-1]) + self.end_slack)
        self._goal, self._done, self._hold_reason = waypoints[-1].copy(), False, None
        self._event(now - self._start, "trajectory", f"{len(points)} SE2 points over {times[-1]:.2f} s to "
                    f"{np.round(points[-1], 3).tolist()}")
        return True

    def hold(self) -> None:
        self.client.stop()
        self._goal = None
        if self._hold_reason != "commanded":
            self._event(self.client.now() - self._start, "hold", "commanded (stop)")
        self._hold_reason = "commanded"

    def advance(self, dt: float) -> RobotState:
        self.client.sleep(check_dt(dt))
        return self.state()


class SimulatedSpotClient:
    """A SpotClient on a simulated clock: tracks the time-parameterised SE2 trajectory (the
    reference interpolated linearly between points) with a saturated proportional controller
    (SimulatedSpotConfig: speed `max_speed`, yaw rate `max_yaw_rate`), integrated in steps of
    `step` seconds; after the end time it stands still. `config`: a SimulatedSpotConfig, a
    mapping of its fields, or None (its defaults)."""

    clock = "sim"

    def __init__(self, start=(0.0, 0.0, 0.0), config: SimulatedSpotConfig | Mapping | None = None):
        config = to_config(SimulatedSpotConfig, config)
        start = np.asarray(start, dtype=np.float64).reshape(-1)
        if start.shape != (3,) or not np.isfinite(start).all():
            raise ValueError(f"start: expected a finite (x, y, heading), got {start.tolist()}")
        self.state = start.copy()
        self.config = config
        self.max_speed, self.max_yaw_rate, self.gain = config.max_speed, config.max_yaw_rate, config.gain
        self.step, self.height = config.step, config.height
        self.time = 0.0
        self._command: tuple[float, np.ndarray, np.ndarray, float] | None = None
        self.commands: list[tuple[float, np.ndarray, np.ndarray, float]] = []
        self.stops = 0

    def now(self) -> float:
        return self.time

    def body_pose(self) -> tuple[np.ndarray, np.ndarray]:
        half = self.state[2] / 2
        return np.array([self.state[0], self.state[1], self.height]), np.array([math.cos(half), 0.0, 0.0, math.sin(half)])

    def send_se2_trajectory(self, points, times, end_time: float) -> None:
        points, times = np.asarray(points, dtype=np.float64), np.asarray(times, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or times.shape != (len(points),) or not np.all(np.diff(times) >= 0):
            raise ValueError(f"SE2 trajectory: expected points [K, 3] and non-decreasing times [K], got "
                             f"{list(points.shape)} and {list(times.shape)}")
        reference = np.concatenate([self.state[None], points])
        self._command = (self.time, reference, np.concatenate([[0.0], times]), float(end_time))
        self.commands.append(self._command)

    def stop(self) -> None:
        self._command = None
        self.stops += 1

    def _reference(self) -> np.ndarray:
        started, points, times, _ = self._command
        t = self.time - started
        k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)) if len(times) > 1 else 0
        if len(times) == 1 or t >= times[-1]:
            return points[-1]
        span = max(times[k + 1] - times[k], 1e-12)
        f = (t - times[k]) / span
        out = points[k] + f * (points[k + 1] - points[k])
        out[2] = points[k][2] + f * wrap(points[k + 1][2] - points[k][2])
        return out

    def sleep(self, seconds: float) -> None:
        steps = max(1, math.ceil(seconds / self.step - 1e-9)) if seconds > 0 else 0
        for _ in range(steps):
            h = seconds / steps
            self.time += h
            if self._command is None or self.time > self._command[3]:
                continue
            target = self._reference()
            velocity = self.gain * (target[:2] - self.state[:2])
            speed = float(np.linalg.norm(velocity))
            if speed > self.max_speed:
                velocity *= self.max_speed / speed
            yaw_rate = float(np.clip(self.gain * wrap(target[2] - self.state[2]), -self.max_yaw_rate, self.max_yaw_rate))
            self.state[:2] += h * velocity
            self.state[2] = wrap(self.state[2] + h * yaw_rate)


class BosdynSpotClient:
    """SpotClient over Boston Dynamics' SDK (`pip install vista[spot]`).

    Args:
        robot: a bosdyn.client.Robot, authenticated and time-synced, powered on and standing,
            whose body lease the caller holds (LeaseKeepAlive).
    """

    clock = "wall"

    def __init__(self, robot):
        try:
            from bosdyn.client.robot_command import RobotCommandBuilder, RobotCommandClient
            from bosdyn.client.robot_state import RobotStateClient
        except ImportError as error:
            raise ImportError("BosdynSpotClient needs the Boston Dynamics SDK: pip install 'vista[spot]'") from error
        self._robot = robot
        self._builder = RobotCommandBuilder
        self._commands = robot.ensure_client(RobotCommandClient.default_service_name)
        self._states = robot.ensure_client(RobotStateClient.default_service_name)

    def now(self) -> float:
        return time.time()

    def sleep(self, seconds: float) -> None:
        time.sleep(seconds)

    def body_pose(self) -> tuple[np.ndarray, np.ndarray]:
        from bosdyn.client.frame_helpers import BODY_FRAME_NAME, ODOM_FRAME_NAME, get_a_tform_b

        snapshot = self._states.get_robot_state().kinematic_state.transforms_snapshot
        pose = get_a_tform_b(snapshot, ODOM_FRAME_NAME, BODY_FRAME_NAME)
        return np.array([pose.x, pose.y, pose.z]), np.array([pose.rot.w, pose.rot.x, pose.rot.y, pose.rot.z])

    def send_se2_trajectory(self, points, times, end_time: float) -> None:
        from bosdyn.api import basic_command_pb2, geometry_pb2, mobility_command_pb2, robot_command_pb2, \
            synchronized_command_pb2, trajectory_pb2
        from bosdyn.client.frame_helpers import ODOM_FRAME_NAME
        from bosdyn.util import seconds_to_duration

        trajectory = trajectory_pb2.SE2Trajectory(points=[
            trajectory_pb2.SE2TrajectoryPoint(
                pose=geometry_pb2.SE2Pose(position=geometry_pb2.Vec2(x=float(x), y=float(y)), angle=float(heading)),
                time_since_reference=seconds_to_duration(float(t)))
            for (x, y, heading), t in zip(points, times)])
        trajectory.reference_time.CopyFrom(self._robot.time_sync.robot_timestamp_from_local_secs(time.time()))
        request = basic_command_pb2.SE2TrajectoryCommand.Request(trajectory=trajectory, se2_frame_name=ODOM_FRAME_NAME)
        params = self._builder._to_any(self._builder.mobility_params())
        mobility = mobility_command_pb2.MobilityCommand.Request(se2_trajectory_request=request, params=params)
        command = robot_command_pb2.RobotCommand(
            synchronized_command=synchronized_command_pb2.SynchronizedCommand.Request(mobility_command=mobility))
        self._commands.robot_command(command, end_time_secs=end_time)

    def stop(self) -> None:
        self._commands.robot_command(self._builder.stop_command())
