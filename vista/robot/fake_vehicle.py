"""A fake PX4 vehicle on the other end of a MAVLink link, for tests and simulated episodes.

    vehicle = FakeVehicle("udpout:127.0.0.1:14540", start=(0, 0, 0), yaw=0.0)
    vehicle.start()
    ...                        # an OffboardBridge on udpin:127.0.0.1:14540 flies it
    vehicle.drop_link(True)    # stop talking and listening, as a dead radio would
    vehicle.stop()

It speaks the part of PX4's protocol the bridge uses (MAVLink 2, common dialect, system 1,
component 1): HEARTBEAT at 1 Hz (MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, PX4 custom modes,
armed flag), LOCAL_POSITION_NED and ATTITUDE at `state_rate_hz` (changed by
MAV_CMD_SET_MESSAGE_INTERVAL), COMMAND_ACK for ARM_DISARM, DO_SET_MODE and
SET_MESSAGE_INTERVAL. As PX4 does, it accepts OFFBOARD only while setpoints stream (one within
the last second) and falls back to POSCTL (hold) when they stop for `offboard_loss_timeout`.

Dynamics (NED inside, as PX4's local frame), integrated at `physics_hz` on its own thread in
wall time: armed and in OFFBOARD with a position + yaw setpoint, the velocity is gain x error,
scaled down to `max_speed` horizontally and `max_vertical_speed` vertically, the yaw rate
yaw_gain x error clipped to `max_yaw_rate`; otherwise it stands still. It cannot go below the
ground (z_ned <= ground). Its attitude tilts with the horizontal velocity as a multirotor's
does (nose down to fly forward: pitch_frd = -tilt x forward speed, roll_frd = tilt x rightward
speed), so the bridge's attitude conversion is exercised.

`setpoints` records every accepted SET_POSITION_TARGET_LOCAL_NED as (monotonic time, x, y, z,
yaw) in NED; setpoints with another type_mask or frame are counted in `ignored_setpoints`.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from vista.config import to_config
from vista.robot.interface import wrap
from vista.robot.px4 import ARMED_FLAG, CUSTOM_MODE_FLAG, MAV_FRAME_LOCAL_NED, MSG_ATTITUDE, MSG_LOCAL_POSITION_NED, \
    POSITION_YAW_MASK, PX4_OFFBOARD, enu_to_ned_setpoint, mavutil

log = logging.getLogger(__name__)

PX4_POSCTL = 3


@dataclass(frozen=True)
class FakeVehicleConfig:
    """Settings of the fake vehicle (configs/robot/mavlink.yaml's `vehicle` starts from these).

    Attributes:
        max_speed, max_vertical_speed: m/s; max_yaw_rate: rad/s; gain, yaw_gain: 1/s.
        state_rate_hz: LOCAL_POSITION_NED / ATTITUDE rate until the bridge asks for another.
        physics_hz: integration rate; offboard_loss_timeout: seconds (PX4 COM_OF_LOSS_T).
        tilt: radians of tilt per m/s of horizontal speed.
    """

    max_speed: float = 2.0
    max_vertical_speed: float = 1.0
    max_yaw_rate: float = 2.0
    gain: float = 2.0
    yaw_gain: float = 3.0
    state_rate_hz: float = 30.0
    physics_hz: float = 100.0
    offboard_loss_timeout: float = 1.0
    tilt: float = 0.1

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_vertical_speed", "max_yaw_rate", "gain", "yaw_gain", "state_rate_hz",
                     "physics_hz", "offboard_loss_timeout"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name}: expected a positive number, got {value!r}")


class FakeVehicle:
    """Vehicle side of a MAVLink link (see the module docstring).

    Args:
        url: pymavlink connection string (the bridge's peer).
        start: initial ENU position (metres); yaw: initial ENU heading (radians).
        config: a FakeVehicleConfig, a mapping of its fields, or None (its defaults).
    """

    def __init__(self, url: str, start=(0.0, 0.0, 0.0), yaw: float = 0.0,
                 config: FakeVehicleConfig | Mapping | None = None):
        config = to_config(FakeVehicleConfig, config)
        start = np.asarray(start, dtype=np.float64).reshape(-1)
        if start.shape != (3,) or not np.isfinite(start).all() or not math.isfinite(yaw):
            raise ValueError(f"start, yaw: expected a finite ENU position [3] and heading, got {start.tolist()}, {yaw!r}")
        m = mavutil()
        self._mav = m.mavlink
        self._conn = m.mavlink_connection(url, dialect="common", source_system=1, source_component=1)
        self.url = url
        ned, yaw_ned = enu_to_ned_setpoint(start, yaw)
        self._lock = threading.Lock()
        self.position = ned  # NED metres
        self.velocity = np.zeros(3)
        self.yaw = yaw_ned  # NED heading
        self.roll = self.pitch = 0.0
        self.ground = float(ned[2])
        self.armed = False
        self.main_mode = PX4_POSCTL
        self.config = config
        self.max_speed, self.max_vertical_speed = float(config.max_speed), float(config.max_vertical_speed)
        self.max_yaw_rate, self.gain, self.yaw_gain = float(config.max_yaw_rate), float(config.gain), float(config.yaw_gain)
        self.tilt = float(config.tilt)
        self.state_period = 1.0 / float(config.state_rate_hz)
        self.physics_dt = 1.0 / float(config.physics_hz)
        self.offboard_loss_timeout = float(config.offboard_loss_timeout)
        self.setpoint: tuple[np.ndarray, float] | None = None
        self.setpoint_at = -math.inf
        self.setpoints: list[tuple[float, float, float, float, float]] = []
        self.ignored_setpoints = 0
        self.commands: list[tuple[int, float, float]] = []
        self.link_down = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._start_time = time.monotonic()

    # -- control ---------------------------------------------------------------------------------

    def start(self) -> "FakeVehicle":
        if self._thread is None:
            self._thread = threading.Thread(target=self._loop, name="vista-fake-vehicle", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._conn.close()
        if self._error is not None:
            raise RuntimeError("fake vehicle thread failed") from self._error

    def drop_link(self, down: bool = True) -> None:
        """Stop (or resume) sending and receiving; the vehicle keeps flying meanwhile."""
        with self._lock:
            self.link_down = bool(down)
        log.info("fake vehicle: link %s", "down" if down else "up")

    @property
    def position_enu(self) -> np.ndarray:
        with self._lock:
            return np.array([self.position[1], self.position[0], -self.position[2]])

    @property
    def yaw_enu(self) -> float:
        with self._lock:
            return wrap(math.pi / 2 - self.yaw)

    @property
    def offboard(self) -> bool:
        return self.main_mode == PX4_OFFBOARD

    def __enter__(self) -> "FakeVehicle":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- the thread ------------------------------------------------------------------------------

    def _loop(self) -> None:
        try:
            now = time.monotonic()
            next_physics, next_state, next_beat = now, now, now
            while not self._stop.is_set():
                now = time.monotonic()
                wait = min(next_physics, next_state, next_beat) - now
                if wait > 0:
                    message = self._conn.recv_match(blocking=True, timeout=min(wait, 0.02))
                    if message is not None and not self.link_down:
                        self._handle(message, time.monotonic())
                    continue
                if now >= next_physics:
                    self._integrate(now)
                    next_physics = max(next_physics + self.physics_dt, now)
                if now >= next_state:
                    if not self.link_down:
                        self._send_state(now)
                    next_state = max(next_state + self.state_period, now)
                if now >= next_beat:
                    if not self.link_down:
                        self._send_heartbeat()
                    next_beat = max(next_beat + 1.0, now)
        except BaseException as error:
            self._error = error
            log.error("fake vehicle thread failed: %s", error)

    def _send_heartbeat(self) -> None:
        base = CUSTOM_MODE_FLAG | (ARMED_FLAG if self.armed else 0)
        self._conn.mav.heartbeat_send(self._mav.MAV_TYPE_QUADROTOR, self._mav.MAV_AUTOPILOT_PX4, base,
                                      self.main_mode << 16, self._mav.MAV_STATE_ACTIVE if self.armed else self._mav.MAV_STATE_STANDBY)

    def _send_state(self, now: float) -> None:
        with self._lock:
            p, v = self.position.copy(), self.velocity.copy()
            roll, pitch, yaw = self.roll, self.pitch, self.yaw
        boot_ms = int((now - self._start_time) * 1000) & 0xFFFFFFFF
        self._conn.mav.local_position_ned_send(boot_ms, *p.tolist(), *v.tolist())
        self._conn.mav.attitude_send(boot_ms, roll, pitch, yaw, 0.0, 0.0, 0.0)

    def _ack(self, command: int, result: int) -> None:
        self._conn.mav.command_ack_send(command, result)

    def _handle(self, message, now: float) -> None:
        kind = message.get_type()
        m = self._mav
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            if message.type_mask != POSITION_YAW_MASK or message.coordinate_frame != MAV_FRAME_LOCAL_NED:
                self.ignored_setpoints += 1
                return
            with self._lock:
                self.setpoint = (np.array([message.x, message.y, message.z], dtype=np.float64), float(message.yaw))
                self.setpoint_at = now
                self.setpoints.append((now, float(message.x), float(message.y), float(message.z), float(message.yaw)))
        elif kind == "COMMAND_LONG":
            command = int(message.command)
            self.commands.append((command, float(message.param1), float(message.param2)))
            if command == m.MAV_CMD_COMPONENT_ARM_DISARM:
                self.armed = message.param1 > 0.5
                self._ack(command, m.MAV_RESULT_ACCEPTED)
            elif command == m.MAV_CMD_DO_SET_MODE:
                mode = int(round(message.param2))
                if mode == PX4_OFFBOARD and now - self.setpoint_at > 1.0:
                    self._ack(command, m.MAV_RESULT_TEMPORARILY_REJECTED)  # PX4: stream setpoints first
                else:
                    self.main_mode = mode
                    self._ack(command, m.MAV_RESULT_ACCEPTED)
            elif command == m.MAV_CMD_SET_MESSAGE_INTERVAL:
                if int(message.param1) in (MSG_LOCAL_POSITION_NED, MSG_ATTITUDE) and message.param2 > 0:
                    self.state_period = float(message.param2) * 1e-6
                    self._ack(command, m.MAV_RESULT_ACCEPTED)
                else:
                    self._ack(command, m.MAV_RESULT_UNSUPPORTED)
            else:
                self._ack(command, m.MAV_RESULT_UNSUPPORTED)

    def _integrate(self, now: float) -> None:
        with self._lock:
            dt = self.physics_dt
            if self.main_mode == PX4_OFFBOARD and now - self.setpoint_at > self.offboard_loss_timeout:
                self.main_mode = PX4_POSCTL
                log.warning("fake vehicle: offboard setpoints lost for %.2f s, switching to POSCTL (hold)",
                            now - self.setpoint_at)
            flying = self.armed and self.main_mode == PX4_OFFBOARD and self.setpoint is not None
            if flying:
                target, target_yaw = self.setpoint
                error = target - self.position
                horizontal = self.gain * error[:2]
                speed = float(np.linalg.norm(horizontal))
                if speed > self.max_speed:
                    horizontal *= self.max_speed / speed
                vertical = float(np.clip(self.gain * error[2], -self.max_vertical_speed, self.max_vertical_speed))
                self.velocity = np.array([horizontal[0], horizontal[1], vertical])
                yaw_rate = float(np.clip(self.yaw_gain * wrap(target_yaw - self.yaw), -self.max_yaw_rate, self.max_yaw_rate))
                self.yaw = wrap(self.yaw + yaw_rate * dt)
            else:
                self.velocity = np.zeros(3)
            self.position = self.position + self.velocity * dt
            if self.position[2] > self.ground:  # NED: below the ground
                self.position[2] = self.ground
                self.velocity[2] = 0.0
            # Body-frame (FRD) horizontal velocity sets the tilt.
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            forward = c * self.velocity[0] + s * self.velocity[1]
            right = -s * self.velocity[0] + c * self.velocity[1]
            self.pitch, self.roll = -self.tilt * forward, self.tilt * right
