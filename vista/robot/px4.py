"""PX4 offboard control over MAVLink (pymavlink), behind the RobotInterface.

    bridge = OffboardBridge(BridgeConfig(url="udpin:0.0.0.0:14540", geofence=[[-5, -5, 0], [5, 5, 3]]))
    bridge.connect()                 # own heartbeat at 1 Hz, waits for the vehicle's and its state
    bridge.start_offboard(); bridge.arm()      # only when told to
    bridge.send_trajectory([[1.0, 0.0, 1.5, 0.0], [2.0, 1.0, 1.5, 1.57]])   # ENU (x, y, z, yaw)
    state = bridge.advance(0.1)      # wall clock: sleeps while the link thread streams
    bridge.close()

URLs are pymavlink's: `udpin:HOST:PORT` listens (PX4 SITL's offboard link: udpin:0.0.0.0:14540;
port 0 picks a free port, see `local_port`), `udpout:HOST:PORT` sends to a listener,
`/dev/ttyACM0` or `serial:/dev/ttyUSB0:921600` for a serial link. MAVLink 2, common dialect.

A link thread owns the connection: it receives HEARTBEAT, LOCAL_POSITION_NED, ATTITUDE,
COMMAND_ACK and STATUSTEXT, sends the bridge's HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER) at
`heartbeat_hz`, and streams SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED, type_mask
0x09F8 = position + yaw) at `rate_hz` (default 20 Hz; PX4 leaves offboard below 2 Hz) from
connect() on, so that PX4 accepts the switch to OFFBOARD. On connect it asks for
LOCAL_POSITION_NED and ATTITUDE at `state_rate_hz` (MAV_CMD_SET_MESSAGE_INTERVAL).

Frames: the project's world is ENU with FLU bodies; PX4's local frame is NED with FRD bodies.
Positions and velocities go through vista.geometry.enu_to_ned / ned_to_enu, headings through
yaw_enu_to_ned (yaw_ned = pi/2 - yaw_enu); attitude: roll is shared, pitch changes sign
(`attitude_frd_ned_to_flu_enu`).

Tracking: the trajectory is the polyline from the vehicle's position at acceptance through the
waypoints; each setpoint is the point `lookahead` metres along it past the vehicle's projection
(pure pursuit, progress never goes back), with the yaw of the waypoint that ends that segment.
The trajectory is done when the vehicle is within `tolerance` of the last waypoint and within
`yaw_tolerance` of its yaw; the bridge then holds there.

Failsafes (each transition logged and recorded in `events`):
- link: the vehicle's state (LOCAL_POSITION_NED or ATTITUDE) older than `state_timeout`
  (0.5 s), or its heartbeat older than `heartbeat_timeout` -> hold at the last known position
  ("link_lost"). Decision: the heartbeat bound defaults to 1.5 s, not 0.5 s, because PX4 sends
  HEARTBEAT at 1 Hz; its state streams at `state_rate_hz`, so a dead link is still caught in
  0.5 s. When the link returns the bridge keeps holding until a new trajectory is sent.
- planner: while tracking, no call of send_trajectory / advance / keepalive for
  `planner_timeout` (0.5 s) -> hold ("planner_silent").
- geofence: a trajectory with any waypoint outside the `geofence` box (ENU [[min], [max]]) is
  refused (send_trajectory returns False) and the bridge holds ("geofence"); the link thread
  checks every tracking setpoint against the box again before sending it.
Holding streams the hold position, so PX4 stays in OFFBOARD and holds; if the bridge itself
dies, PX4's own offboard-loss failsafe (COM_OF_LOSS_T, COM_OBL_RC_ACT) takes over.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from vista.geometry import enu_to_ned, ned_to_enu, yaw_enu_to_ned
from vista.config import to_config
from vista.robot.interface import RobotInterface, RobotState, check_dt, wrap

log = logging.getLogger(__name__)

POSITION_YAW_MASK = 0x09F8  # ignore velocity, acceleration, force, yaw rate
MAV_FRAME_LOCAL_NED = 1
PX4_MAIN_MODES = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED", 8: "RATTITUDE"}
PX4_OFFBOARD = 6
ARMED_FLAG = 128  # MAV_MODE_FLAG_SAFETY_ARMED
CUSTOM_MODE_FLAG = 1  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MSG_ATTITUDE, MSG_LOCAL_POSITION_NED = 30, 32


def mavutil():
    """pymavlink's mavutil with MAVLink 2 (PX4's protocol version) selected."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil as module

    return module


def enu_to_ned_setpoint(position_enu, yaw_enu: float) -> tuple[np.ndarray, float]:
    """(position NED [3], yaw NED wrapped to [-pi, pi)) of an ENU position and heading."""
    ned = enu_to_ned(torch.as_tensor(np.asarray(position_enu, dtype=np.float64))).numpy()
    return ned, wrap(float(yaw_enu_to_ned(torch.tensor(float(yaw_enu), dtype=torch.float64))))


def ned_to_enu_vector(vector_ned) -> np.ndarray:
    """A NED position or velocity [3] in ENU."""
    return ned_to_enu(torch.as_tensor(np.asarray(vector_ned, dtype=np.float64))).numpy()


def attitude_frd_ned_to_flu_enu(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of an FRD body in NED (MAVLink ATTITUDE) as the project's FLU body in
    ENU: the body y and z axes flip, so pitch changes sign; yaw_enu = pi/2 - yaw_ned."""
    return float(roll), float(-pitch), wrap(float(yaw_enu_to_ned(torch.tensor(float(yaw), dtype=torch.float64))))


@dataclass
class BridgeConfig:
    """Settings of the offboard bridge (see the module docstring; configs/robot/mavlink.yaml).

    Attributes:
        url: pymavlink connection string.
        rate_hz: setpoint stream rate (>= 2 for PX4; 20 by default).
        heartbeat_hz: the bridge's own heartbeat rate.
        state_rate_hz: LOCAL_POSITION_NED / ATTITUDE rate asked of the vehicle.
        state_timeout, heartbeat_timeout, planner_timeout: failsafe ages, seconds.
        geofence: [[xmin, ymin, zmin], [xmax, ymax, zmax]] ENU metres, or None.
        altitude: z (ENU, metres) of [K, 3] (x, y, yaw) waypoints, or None: the flying height of
            whoever builds the bridge, to be filled in before it is (make_robot sets the robot's
            camera height; configs/robot/mavlink.yaml has null). OffboardBridge needs a number.
        lookahead: pure-pursuit distance along the trajectory, metres.
        tolerance, yaw_tolerance: goal reached within these (metres, radians).
        connect_timeout, command_timeout: seconds to wait for the vehicle / a COMMAND_ACK.
        prestream: seconds of setpoint stream before asking for OFFBOARD (PX4 wants about 1 s).
        command_retries: sends of a COMMAND_LONG before giving up.
        source_system, source_component: the bridge's MAVLink ids (191: onboard computer).
    """

    url: str = "udpin:0.0.0.0:14540"
    rate_hz: float = 20.0
    heartbeat_hz: float = 1.0
    state_rate_hz: float = 50.0
    state_timeout: float = 0.5
    heartbeat_timeout: float = 1.5
    planner_timeout: float = 0.5
    geofence: list | None = None
    altitude: float | None = 1.5
    lookahead: float = 1.0
    tolerance: float = 0.15
    yaw_tolerance: float = 0.1
    connect_timeout: float = 10.0
    command_timeout: float = 1.0
    prestream: float = 1.0
    command_retries: int = 3
    source_system: int = 245
    source_component: int = 191

    def __post_init__(self) -> None:
        for name in ("rate_hz", "heartbeat_hz", "state_rate_hz", "state_timeout", "heartbeat_timeout",
                     "planner_timeout", "lookahead", "tolerance", "yaw_tolerance", "connect_timeout", "command_timeout"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name}: expected a positive number, got {value!r}")
        if isinstance(self.prestream, bool) or not (isinstance(self.prestream, (int, float)) and self.prestream >= 0):
            raise ValueError(f"prestream: expected seconds >= 0, got {self.prestream!r}")
        if isinstance(self.command_retries, bool) or not isinstance(self.command_retries, int) or self.command_retries < 1:
            raise ValueError(f"command_retries: expected a positive integer, got {self.command_retries!r}")
        if self.rate_hz < 2.0:
            raise ValueError(f"rate_hz: expected >= 2 Hz (PX4 leaves offboard below 2 Hz), got {self.rate_hz}")
        if self.geofence is not None:
            box = np.asarray(self.geofence, dtype=np.float64)
            if box.shape != (2, 3) or not np.isfinite(box).all() or not (box[1] > box[0]).all():
                raise ValueError(f"geofence: expected [[xmin, ymin, zmin], [xmax, ymax, zmax]] with max > min, got {self.geofence!r}")
            self.geofence = box.tolist()
        if not isinstance(self.url, str) or not self.url:
            raise ValueError(f"url: expected a pymavlink connection string, got {self.url!r}")

    def inside(self, points: np.ndarray) -> np.ndarray:
        """[N] bool: ENU points [N, 3] inside the geofence (all True without one)."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if self.geofence is None:
            return np.ones(len(points), dtype=bool)
        box = np.asarray(self.geofence)
        return ((points >= box[0]) & (points <= box[1])).all(axis=1)


@dataclass
class _Vehicle:
    """What the link thread last heard, on time.monotonic()."""

    system: int | None = None
    component: int | None = None
    heartbeat_at: float = -math.inf
    position_at: float = -math.inf
    attitude_at: float = -math.inf
    position_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_mode: int = 0
    custom_mode: int = 0

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & ARMED_FLAG)

    @property
    def main_mode(self) -> str:
        return PX4_MAIN_MODES.get((self.custom_mode >> 16) & 0xFF, f"mode {(self.custom_mode >> 16) & 0xFF}")


class _Pursuit:
    """Pure pursuit along a polyline [K, 4] (x, y, z, yaw) with monotone progress."""

    def __init__(self, start: np.ndarray, waypoints: np.ndarray, yaw0: float):
        self.waypoints = waypoints
        self.points = np.concatenate([start[None], waypoints[:, :3]], axis=0)
        self.yaws = np.concatenate([[yaw0], waypoints[:, 3]])
        lengths = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.arc = np.concatenate([[0.0], np.cumsum(lengths)])
        self.progress = 0.0

    def target(self, position: np.ndarray, lookahead: float) -> tuple[np.ndarray, float]:
        a, b = self.points[:-1], self.points[1:]
        ab = b - a
        length2 = np.maximum((ab * ab).sum(axis=1), 1e-18)
        t = np.clip(((position - a) * ab).sum(axis=1) / length2, 0.0, 1.0)
        along = self.arc[:-1] + t * np.sqrt(length2)
        distance = np.linalg.norm(a + t[:, None] * ab - position, axis=1)
        # Only points ahead of the progress and within reach count (a path may pass near itself).
        window = (along >= self.progress - 1e-9) & (along <= self.progress + 2.0 * lookahead)
        if window.any():
            best = np.where(window, distance, np.inf).argmin()
            self.progress = max(self.progress, float(along[best]))
        goal = min(self.progress + lookahead, float(self.arc[-1]))
        segment = int(np.clip(np.searchsorted(self.arc, goal, side="left") - 1, 0, len(self.arc) - 2))
        span = max(self.arc[segment + 1] - self.arc[segment], 1e-12)
        fraction = float(np.clip((goal - self.arc[segment]) / span, 0.0, 1.0))
        point = self.points[segment] + fraction * (self.points[segment + 1] - self.points[segment])
        return point, float(self.yaws[segment + 1])


class OffboardBridge(RobotInterface):
    """PX4 offboard bridge (see the module docstring). `config` may be a BridgeConfig, a
    mapping of its fields, or a URL string."""

    clock = "wall"

    def __init__(self, config: BridgeConfig | dict | str | None = None):
        super().__init__()
        if isinstance(config, str):
            config = BridgeConfig(url=config)
        self.config = to_config(BridgeConfig, config, "bridge")
        if self.config.altitude is None:
            raise ValueError("bridge.altitude: expected metres; null (the caller's flying height) is for make_robot "
                             "to fill in with the robot's camera height")
        self.default_height = float(self.config.altitude)
        self._mavutil = mavutil()
        try:
            self._conn = self._mavutil.mavlink_connection(self.config.url, dialect="common",
                                                          source_system=self.config.source_system,
                                                          source_component=self.config.source_component,
                                                          autoreconnect=True)
        except Exception as error:
            raise ValueError(f"url: cannot open MAVLink connection {self.config.url!r}: {error}") from error
        self._mav = self._mavutil.mavlink
        self._start = time.monotonic()
        self._lock = threading.RLock()
        self._send_lock = threading.Lock()
        self._acks: dict[int, tuple[int, float]] = {}
        self._ack_event = threading.Condition(self._lock)
        self.vehicle = _Vehicle()
        self._pursuit: _Pursuit | None = None
        self._hold_reason: str | None = "start"
        self._hold_at: tuple[np.ndarray, float] | None = None
        self._done = False
        self._link_lost = False
        self._last_contact = time.monotonic()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self.setpoints_sent = 0
        self._stream_started = math.inf
        self.setpoint_times: list[float] = []  # monotonic send times of the last 200 setpoints
        self.fence_refusals = 0
        self.overruns = 0

    # -- properties ------------------------------------------------------------------------------

    @property
    def local_port(self) -> int | None:
        """The local UDP port (udpin:...:0 binds a free one), or None for other links."""
        port = getattr(self._conn, "port", None)
        try:
            return int(port.getsockname()[1])
        except (AttributeError, OSError, TypeError):
            return None

    def _now(self) -> float:
        return time.monotonic() - self._start

    def _fresh(self, now: float) -> bool:
        v, c = self.vehicle, self.config
        state_age = now - min(v.position_at, v.attitude_at)
        return state_age <= c.state_timeout and now - v.heartbeat_at <= c.heartbeat_timeout

    # -- connection ------------------------------------------------------------------------------

    def connect(self, timeout: float | None = None) -> RobotState:
        """Start the link thread, wait for the vehicle's heartbeat and state, ask for the state
        rate, and start streaming hold setpoints at the current position. Raises TimeoutError."""
        timeout = self.config.connect_timeout if timeout is None else float(timeout)
        if self._thread is None:
            self._thread = threading.Thread(target=self._loop, name="vista-offboard-bridge", daemon=True)
            self._thread.start()
        deadline = time.monotonic() + timeout
        with self._lock:
            while True:
                v = self.vehicle
                if v.system is not None and v.position_at > -math.inf and v.attitude_at > -math.inf:
                    break
                if not self._ack_event.wait(timeout=max(0.0, min(0.05, deadline - time.monotonic()))):
                    pass
                self._raise_thread_error()
                if time.monotonic() >= deadline:
                    heard = "a heartbeat" if v.system is not None else "no heartbeat"
                    raise TimeoutError(f"{self.config.url}: no vehicle state within {timeout} s (heard {heard}); "
                                       "is the vehicle sending HEARTBEAT, LOCAL_POSITION_NED and ATTITUDE?")
            self._hold_here()
            self._event(self._now(), "connected", f"system {v.system} component {v.component}, mode {v.main_mode}, "
                        f"{'armed' if v.armed else 'disarmed'}")
        for message_id in (MSG_LOCAL_POSITION_NED, MSG_ATTITUDE):
            self._command(self._mav.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, 1e6 / self.config.state_rate_hz,
                          require=False)
        return self.state()

    def arm(self) -> None:
        """Arm the vehicle (COMMAND_LONG ARM_DISARM); the ACCEPTED ack confirms it (the heartbeat
        follows within a second). Raises RuntimeError when refused or unacknowledged."""
        self._command(self._mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        self._event(self._now(), "armed", "vehicle armed")

    def disarm(self) -> None:
        self._command(self._mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        self._event(self._now(), "disarmed", "vehicle disarmed")

    def start_offboard(self) -> None:
        """Switch PX4 to OFFBOARD (DO_SET_MODE, custom main mode 6) once setpoints have streamed
        for `prestream` seconds."""
        with self._lock:
            while not self.setpoint_times or time.monotonic() - self._stream_started < self.config.prestream:
                self._raise_thread_error()
                self._ack_event.wait(timeout=0.02)
        self._command(self._mav.MAV_CMD_DO_SET_MODE, CUSTOM_MODE_FLAG, PX4_OFFBOARD, 0)
        self._event(self._now(), "offboard", "vehicle in OFFBOARD")

    def _command(self, command: int, p1: float = 0, p2: float = 0, p3: float = 0, *, require: bool = True) -> bool:
        """COMMAND_LONG with retries (confirmation counts up); True once ACCEPTED."""
        v = self.vehicle
        if v.system is None:
            raise RuntimeError("connect() first: no vehicle heard yet")
        for confirmation in range(int(self.config.command_retries)):
            sent = time.monotonic()
            with self._send_lock:
                self._conn.mav.command_long_send(v.system, v.component, command, confirmation, p1, p2, p3, 0, 0, 0, 0)
            deadline = sent + self.config.command_timeout
            with self._lock:
                while time.monotonic() < deadline:
                    ack = self._acks.get(command)
                    if ack is not None and ack[1] >= sent:
                        if ack[0] == self._mav.MAV_RESULT_ACCEPTED:
                            return True
                        if require:
                            raise RuntimeError(f"{self.config.url}: command {command} refused by the vehicle (MAV_RESULT {ack[0]})")
                        log.warning("vehicle refused command %d (MAV_RESULT %d)", command, ack[0])
                        return False
                    self._ack_event.wait(timeout=0.02)
        if require:
            raise RuntimeError(f"{self.config.url}: no COMMAND_ACK for command {command} after "
                               f"{self.config.command_retries} tries of {self.config.command_timeout} s")
        log.warning("no COMMAND_ACK for command %d", command)
        return False

    # -- RobotInterface --------------------------------------------------------------------------

    def state(self) -> RobotState:
        self._raise_thread_error()
        with self._lock:
            v = self.vehicle
            now = self._now()
            roll, pitch, yaw = attitude_frd_ned_to_flu_enu(*v.attitude)
            return RobotState(time=now, position=ned_to_enu_vector(v.position_ned), yaw=yaw, roll=roll, pitch=pitch,
                              velocity=ned_to_enu_vector(v.velocity_ned),
                              mode="holding" if self._hold_reason else "tracking", hold_reason=self._hold_reason,
                              done=self._done, age=time.monotonic() - min(v.position_at, v.attitude_at))

    def _send(self, waypoints: np.ndarray) -> bool:
        self._raise_thread_error()
        with self._lock:
            if self.vehicle.system is None:
                raise RuntimeError("connect() first: no vehicle heard yet")
            self._last_contact = time.monotonic()
            now = self._now()
            inside = self.config.inside(waypoints[:, :3])
            if not inside.all():
                bad = int(np.argmin(inside))
                self._event(now, "geofence", f"trajectory refused: waypoint {bad} {np.round(waypoints[bad, :3], 3).tolist()} "
                            f"is outside the geofence {self.config.geofence}", logging.WARNING)
                self._enter_hold("geofence", now)
                return False
            if self._link_lost:
                self._event(now, "refused", "trajectory refused: the vehicle link is lost", logging.WARNING)
                return False
            roll, pitch, yaw = attitude_frd_ned_to_flu_enu(*self.vehicle.attitude)
            self._pursuit = _Pursuit(ned_to_enu_vector(self.vehicle.position_ned), waypoints, yaw)
            self._hold_reason, self._done = None, False
            self._event(now, "trajectory", f"{len(waypoints)} waypoints to {np.round(waypoints[-1], 3).tolist()}")
            return True

    def hold(self) -> None:
        with self._lock:
            self._last_contact = time.monotonic()
            self._enter_hold("commanded", self._now())

    def keepalive(self) -> None:
        """Tell the bridge the planner is alive without a new trajectory."""
        with self._lock:
            self._last_contact = time.monotonic()

    def advance(self, dt: float) -> RobotState:
        """Sleep dt seconds of wall time (the planner counts as alive meanwhile)."""
        dt = check_dt(dt)
        end = time.monotonic() + dt
        while True:
            self.keepalive()
            self._raise_thread_error()
            left = end - time.monotonic()
            if left <= 0:
                break
            time.sleep(min(left, 0.05))
        self.keepalive()
        return self.state()

    def _shutdown(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        try:
            self._conn.close()
        except Exception as error:  # closing a dead link must not mask the caller's error
            log.warning("closing %s: %s", self.config.url, error)

    # -- holding ---------------------------------------------------------------------------------

    def _hold_here(self) -> None:
        v = self.vehicle
        _, _, yaw = attitude_frd_ned_to_flu_enu(*v.attitude)
        self._hold_at = (ned_to_enu_vector(v.position_ned), yaw)

    def _enter_hold(self, reason: str, now: float, level: int = logging.INFO) -> None:
        """Hold at the vehicle's current (last known) position; the caller holds self._lock."""
        if self._hold_reason == reason:
            return
        self._pursuit = None
        if self.vehicle.position_at > -math.inf:
            self._hold_here()
        self._hold_reason = reason
        where = "nowhere yet" if self._hold_at is None else np.round(self._hold_at[0], 3).tolist()
        self._event(now, "hold", f"{reason}: holding at {where}", level)

    # -- the link thread -------------------------------------------------------------------------

    def _raise_thread_error(self) -> None:
        if self._error is not None:
            raise RuntimeError(f"{self.config.url}: the MAVLink link thread failed") from self._error

    def _loop(self) -> None:
        try:
            period = 1.0 / self.config.rate_hz
            beat = 1.0 / self.config.heartbeat_hz
            next_setpoint = next_beat = time.monotonic()
            while not self._stop.is_set():
                now = time.monotonic()
                wait = min(next_setpoint, next_beat) - now
                if wait > 0:
                    message = self._conn.recv_match(blocking=True, timeout=min(wait, 0.05))
                    if message is not None:
                        self._handle(message)
                    continue
                if now >= next_beat:
                    with self._send_lock:
                        self._conn.mav.heartbeat_send(self._mav.MAV_TYPE_ONBOARD_CONTROLLER, self._mav.MAV_AUTOPILOT_INVALID,
                                                      0, 0, self._mav.MAV_STATE_ACTIVE)
                    next_beat += beat
                if now >= next_setpoint:
                    self._tick(now)
                    next_setpoint += period
                    if next_setpoint < now:  # fell behind by a whole period: do not burst to catch up
                        self.overruns += 1
                        next_setpoint = now + period
        except BaseException as error:  # surfaced to the caller by state() / advance()
            self._error = error
            log.error("MAVLink link thread failed: %s", error)

    def _handle(self, message) -> None:
        kind = message.get_type()
        now = time.monotonic()
        with self._lock:
            v = self.vehicle
            if kind == "HEARTBEAT":
                if message.autopilot == self._mav.MAV_AUTOPILOT_INVALID:
                    return  # a GCS or another companion, not the autopilot
                if v.system is None:
                    v.system, v.component = message.get_srcSystem(), message.get_srcComponent()
                if message.get_srcSystem() != v.system:
                    return
                armed_before, mode_before = v.armed, v.main_mode
                v.heartbeat_at, v.base_mode, v.custom_mode = now, int(message.base_mode), int(message.custom_mode)
                if v.armed != armed_before or v.main_mode != mode_before:
                    log.info("vehicle %s, mode %s", "armed" if v.armed else "disarmed", v.main_mode)
            elif v.system is None or message.get_srcSystem() != v.system:
                return
            elif kind == "LOCAL_POSITION_NED":
                v.position_at = now
                v.position_ned = np.array([message.x, message.y, message.z], dtype=np.float64)
                v.velocity_ned = np.array([message.vx, message.vy, message.vz], dtype=np.float64)
            elif kind == "ATTITUDE":
                v.attitude_at = now
                v.attitude = (float(message.roll), float(message.pitch), float(message.yaw))
            elif kind == "COMMAND_ACK":
                self._acks[int(message.command)] = (int(message.result), now)
            elif kind == "STATUSTEXT":
                log.info("vehicle: %s", message.text)
            self._ack_event.notify_all()

    def _tick(self, monotonic_now: float) -> None:
        with self._lock:
            v, c = self.vehicle, self.config
            if v.system is None or v.position_at == -math.inf:
                return
            now = self._now()
            fresh = self._fresh(monotonic_now)
            if not fresh and not self._link_lost:
                self._link_lost = True
                age = monotonic_now - min(v.position_at, v.attitude_at)
                beat_age = monotonic_now - v.heartbeat_at
                self._event(now, "link_lost", f"vehicle state {age:.3f} s old, heartbeat {beat_age:.3f} s old",
                            logging.WARNING)
                self._enter_hold("link_lost", now, logging.WARNING)
            elif fresh and self._link_lost:
                self._link_lost = False
                self._event(now, "link_restored", "vehicle state is fresh again; holding until a new trajectory")
            if self._pursuit is not None and monotonic_now - self._last_contact > c.planner_timeout:
                self._event(now, "planner_silent", f"no planner call for {monotonic_now - self._last_contact:.3f} s",
                            logging.WARNING)
                self._enter_hold("planner_silent", now, logging.WARNING)
            position = ned_to_enu_vector(v.position_ned)
            if self._pursuit is not None:
                goal = self._pursuit.waypoints[-1]
                _, _, yaw = attitude_frd_ned_to_flu_enu(*v.attitude)
                if np.linalg.norm(position - goal[:3]) <= c.tolerance and abs(wrap(yaw - goal[3])) <= c.yaw_tolerance:
                    self._done = True
                    self._pursuit = None
                    self._hold_at = (goal[:3].copy(), float(goal[3]))
                    self._hold_reason = "goal_reached"
                    self._event(now, "goal_reached", f"at {np.round(position, 3).tolist()}")
            if self._pursuit is not None:
                target, yaw = self._pursuit.target(position, c.lookahead)
                if not c.inside(target)[0]:
                    self.fence_refusals += 1
                    self._event(now, "geofence", f"setpoint {np.round(target, 3).tolist()} outside the geofence refused",
                                logging.WARNING)
                    self._enter_hold("geofence", now, logging.WARNING)
            if self._pursuit is None:
                if self._hold_at is None:
                    return
                target, yaw = self._hold_at
            ned, yaw_ned = enu_to_ned_setpoint(target, yaw)
            boot_ms = int((monotonic_now - self._start) * 1000) & 0xFFFFFFFF
            with self._send_lock:
                self._conn.mav.set_position_target_local_ned_send(
                    boot_ms, v.system, v.component, MAV_FRAME_LOCAL_NED, POSITION_YAW_MASK,
                    float(ned[0]), float(ned[1]), float(ned[2]), 0, 0, 0, 0, 0, 0, float(yaw_ned), 0)
            if not self.setpoints_sent:
                self._stream_started = monotonic_now
            self.setpoints_sent += 1
            self.setpoint_times.append(monotonic_now)
            del self.setpoint_times[:-200]
