"""Planar robot: single integrator with yaw, a mounted camera, disc collision, a path follower.

State s = [x, y, psi] (metres, metres, radians; psi counter-clockwise from world +x), control
u = [dx, dy, dpsi] (world-frame velocity in m/s and yaw rate in rad/s), as in the paper's
problem formulation. One step is s' = s + dt * clip(u), psi wrapped to [-pi, pi).

Limit rule (`RobotModel.clip`): the planar velocity is scaled down uniformly to the speed
limit, keeping its direction (clipping each axis separately would bend diagonal motion), and
the yaw rate is clamped to +-max_yaw_rate.

The camera sits at `camera_height` above the floor at the robot's (x, y), looks along the
heading, tipped down by `camera_pitch` (radians; positive looks down), with pose
[x, y, z, roll, pitch, yaw] turned into an OpenCV c2w by vista.geometry.pose6_to_c2w.

Collision: the robot is a disc of `radius`; it collides where the exact clearance of its centre
to the scene's collision footprints (objects' parts and walls in the robot's height band:
`Scene.clearance`) is below the radius.

Everything is batched over leading dimensions of s and u (torch ops); numpy input is accepted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from vista.checks import as_tensor, check_positive
from vista.geometry import pose6_to_c2w


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """Angles wrapped to [-pi, pi)."""
    return torch.remainder(angle + math.pi, 2 * math.pi) - math.pi


def _states(value, name: str) -> torch.Tensor:
    dtype = value.dtype if isinstance(value, torch.Tensor) and value.is_floating_point() else torch.float32
    device = value.device if isinstance(value, torch.Tensor) else "cpu"
    tensor = as_tensor(value, name, device=device, dtype=dtype)
    if tensor.ndim == 0 or tensor.shape[-1] != 3:
        raise ValueError(f"{name}: expected shape [..., 3] (x, y, psi), got {list(tensor.shape)}")
    return tensor


@dataclass(frozen=True)
class RobotModel:
    """Limits and camera mount of the planar robot.

    Attributes:
        max_speed: planar speed limit, m/s.
        max_yaw_rate: yaw-rate limit, rad/s.
        radius: disc radius for collision checks, m.
        camera_height: camera height above the floor, m.
        camera_pitch: camera pitch, radians (positive looks down).
    """

    max_speed: float = 0.5
    max_yaw_rate: float = 1.0
    radius: float = 0.25
    camera_height: float = 1.0
    camera_pitch: float = 0.0

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_yaw_rate", "radius", "camera_height"):
            check_positive(getattr(self, name), name)
        if not abs(self.camera_pitch) < math.pi / 2:
            raise ValueError(f"camera_pitch: expected a value in (-pi/2, pi/2), got {self.camera_pitch!r}")

    def clip(self, u) -> torch.Tensor:
        """Controls [..., 3] within the limits (see the module docstring for the rule)."""
        u = _states(u, "u")
        speed = u[..., :2].norm(dim=-1, keepdim=True)
        scale = torch.clamp(self.max_speed / torch.clamp(speed, min=1e-12), max=1.0)
        yaw_rate = torch.clamp(u[..., 2:], -self.max_yaw_rate, self.max_yaw_rate)
        return torch.cat([u[..., :2] * scale, yaw_rate], dim=-1)

    def step(self, s, u, dt: float) -> torch.Tensor:
        """Next states [..., 3] after `dt` seconds of the clipped control u [..., 3] from s [..., 3]."""
        check_positive(dt, "dt")
        s = _states(s, "s")
        u = self.clip(u).to(s)
        out = s + dt * u
        return torch.cat([out[..., :2], wrap_angle(out[..., 2:])], dim=-1)

    def camera_pose(self, s) -> torch.Tensor:
        """Camera poses [..., 6] = (x, y, z, roll, pitch, yaw) of states s [..., 3]."""
        s = _states(s, "s")
        height = torch.full_like(s[..., :1], self.camera_height)
        zero = torch.zeros_like(height)
        pitch = torch.full_like(height, self.camera_pitch)
        return torch.cat([s[..., :2], height, zero, pitch, s[..., 2:]], dim=-1)

    def camera_c2w(self, s) -> torch.Tensor:
        """OpenCV camera-to-world [..., 4, 4] of states s [..., 3]."""
        return pose6_to_c2w(self.camera_pose(s))

    def collides(self, scene, s) -> torch.Tensor:
        """[...] bool: the disc robot at states s [..., 3] overlaps an obstacle of `scene`."""
        s = _states(s, "s")
        xy = s[..., :2].detach().cpu().double().numpy().reshape(-1, 2)
        hit = scene.clearance(xy) < self.radius
        return torch.as_tensor(hit, device=s.device).reshape(s.shape[:-1])


def step(s, u, dt: float, model: RobotModel | None = None) -> torch.Tensor:
    """`RobotModel.step` of the default (or given) model."""
    return (model or RobotModel()).step(s, u, dt)


@dataclass
class Trajectory:
    """A simulated run.

    Attributes:
        states: [T + 1, 3] states, the first being the start.
        controls: [T, 3] clipped controls applied.
        times: [T + 1] seconds.
        blocked: number of steps refused because they would collide.
        reached: whether the last waypoint was reached.
    """

    states: torch.Tensor
    controls: torch.Tensor
    times: torch.Tensor
    blocked: int
    reached: bool


@dataclass
class PathFollower:
    """Tracks a waypoint list with a saturated proportional controller.

    The robot drives towards the current waypoint at gain * error (saturated by the model's
    limits) and switches to the next one within `tolerance` metres (the last one: within
    `tolerance` and, when headings are given, within `yaw_tolerance` of its heading). The
    heading turns towards the given waypoint yaw, or else towards the direction of travel.

    Args:
        model: the robot.
        waypoints: [K, 2] (x, y) or [K, 3] (x, y, psi).
        tolerance: switching distance, metres.
        gain: proportional gain on position error, 1/s.
        yaw_gain: proportional gain on heading error, 1/s.
        yaw_tolerance: final heading tolerance, radians.
    """

    model: RobotModel
    waypoints: torch.Tensor
    tolerance: float = 0.1
    gain: float = 2.0
    yaw_gain: float = 2.0
    yaw_tolerance: float = 0.05
    index: int = field(default=0)

    def __post_init__(self) -> None:
        waypoints = as_tensor(self.waypoints, "waypoints", dtype=torch.float64)
        if waypoints.ndim != 2 or waypoints.shape[1] not in (2, 3) or waypoints.shape[0] == 0:
            raise ValueError(f"waypoints: expected shape [K > 0, 2] or [K > 0, 3], got {list(waypoints.shape)}")
        self.waypoints = waypoints
        check_positive(self.tolerance, "tolerance")
        check_positive(self.gain, "gain")
        check_positive(self.yaw_gain, "yaw_gain")

    @property
    def done(self) -> bool:
        return self.index >= len(self.waypoints)

    def _reached(self, s: torch.Tensor, k: int) -> bool:
        goal = self.waypoints[k]
        close = float((goal[:2] - s[:2]).norm()) <= self.tolerance
        if close and k == len(self.waypoints) - 1 and self.waypoints.shape[1] == 3:
            close = abs(float(wrap_angle(goal[2] - s[2]))) <= self.yaw_tolerance
        return close

    def control(self, s) -> torch.Tensor:
        """Control [3] (already within the limits) for state s [3]; zero once done."""
        s = _states(s, "s").double()
        while not self.done and self._reached(s, self.index):
            self.index += 1
        if self.done:
            return torch.zeros(3, dtype=torch.float64)
        goal = self.waypoints[self.index]
        velocity = self.gain * (goal[:2] - s[:2])
        if self.waypoints.shape[1] == 3 and (self.index == len(self.waypoints) - 1 or velocity.norm() < 1e-6):
            heading = goal[2]
        elif velocity.norm() > 1e-6:
            heading = torch.atan2(velocity[1], velocity[0])
        else:
            heading = s[2]
        yaw_rate = self.yaw_gain * wrap_angle(heading - s[2])
        return self.model.clip(torch.cat([velocity, yaw_rate.reshape(1)]))

    def run(self, s0, dt: float, max_steps: int = 10_000, scene=None) -> Trajectory:
        """Follow the waypoints from s0 [3] for at most max_steps steps of dt seconds.

        With a scene, a step whose end state collides is refused (the robot stays and turns
        only); refusals are counted in `Trajectory.blocked`.
        """
        check_positive(dt, "dt")
        state = _states(s0, "s0").double().reshape(3)
        states, controls, blocked = [state], [], 0
        for _ in range(int(max_steps)):
            u = self.control(state)
            if self.done:
                break
            nxt = self.model.step(state, u, dt)
            if scene is not None and bool(self.model.collides(scene, nxt)):
                blocked += 1
                nxt = torch.cat([state[:2], nxt[2:]])
            controls.append(u)
            states.append(nxt)
            state = nxt
        states_t = torch.stack(states).float()
        controls_t = torch.stack(controls).float() if controls else torch.zeros(0, 3)
        times = torch.arange(len(states), dtype=torch.float32) * dt
        return Trajectory(states_t, controls_t, times, blocked, self.done)

