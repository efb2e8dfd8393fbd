"""Frames and poses at the project's edges.

Inside the project cameras are OpenCV (x right, y down, z forward), the world is right-handed
with z up, units are metres and radians. This module converts from the outside conventions:

- OpenGL / Blender / nerfstudio cameras look down -z with y up: `opengl_to_opencv` flips the
  camera's y and z axes (its own inverse).
- MAVLink's local frame is NED (x north, y east, z down); the project's world is ENU
  (x east, y north, z up): `enu_to_ned` / `ned_to_enu` swap x, y and negate z.
- Robot camera pose x = [x, y, z, roll, pitch, yaw]: the body frame is FLU (x forward, y left,
  z up) with R = Rz(yaw) Ry(pitch) Rx(roll), so positive pitch tips the nose down; the camera
  looks along body +x (OpenCV axes: cam x = -body y, cam y = -body z, cam z = body x).

`intrinsics_from_fov` gives the K of a centred pinhole with square pixels (the simulator's and
the planners' cameras); `vista.cameras.Cameras` carries K with poses and image size.

All functions take numpy arrays or torch tensors with arbitrary leading batch dimensions and
return torch tensors (float32 unless the input was float64); `quat_to_rotmat` (quaternions
(w, x, y, z) to rotation matrices, used inside autograd graphs) takes torch tensors only.
"""

from __future__ import annotations

import math

import torch

from vista.checks import as_tensor, check_positive

_OPENGL_FLIP = torch.diag(torch.tensor([1.0, -1.0, -1.0, 1.0]))
# Columns: the OpenCV camera axes expressed in the FLU body frame.
_BODY_FROM_CAMERA = torch.tensor([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def _float(value, name: str, last: tuple[int, ...]) -> torch.Tensor:
    dtype = value.dtype if isinstance(value, torch.Tensor) and value.dtype == torch.float64 else torch.float32
    device = value.device if isinstance(value, torch.Tensor) else "cpu"
    tensor = as_tensor(value, name, device=device, dtype=dtype)
    if tuple(tensor.shape[tensor.ndim - len(last):]) != last:
        raise ValueError(f"{name}: expected shape [..., {', '.join(map(str, last))}], got {list(tensor.shape)}")
    return tensor


def opengl_to_opencv(c2w) -> torch.Tensor:
    """Convert camera-to-world [..., 4, 4] between OpenGL and OpenCV camera axes (an involution)."""
    c2w = _float(c2w, "c2w", (4, 4))
    return c2w @ _OPENGL_FLIP.to(c2w)


opencv_to_opengl = opengl_to_opencv


def invert_rigid(m, *, check: bool = True) -> torch.Tensor:
    """Inverse of rigid transforms [..., 4, 4] (rotation transposed, translation rotated back).

    check=False: `m` is a float tensor that was already checked (a Cameras' c2w), so no host sync.
    """
    if check:
        m = _float(m, "transform", (4, 4))
    rotation_t = m[..., :3, :3].transpose(-1, -2)
    out = torch.zeros_like(m)
    out[..., :3, :3] = rotation_t
    out[..., :3, 3] = -(rotation_t @ m[..., :3, 3:4])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def enu_to_ned(xyz) -> torch.Tensor:
    """Points or vectors [..., 3] from ENU to NED (also NED to ENU: the map is an involution)."""
    xyz = _float(xyz, "xyz", (3,))
    return torch.stack([xyz[..., 1], xyz[..., 0], -xyz[..., 2]], dim=-1)


ned_to_enu = enu_to_ned


def yaw_enu_to_ned(yaw):
    """Heading from ENU (counter-clockwise from east) to NED (clockwise from north); an involution."""
    return torch.pi / 2 - torch.as_tensor(yaw)


def rotation_rpy(roll, pitch, yaw) -> torch.Tensor:
    """R = Rz(yaw) Ry(pitch) Rx(roll) for tensors of equal shape; returns [..., 3, 3]."""
    cr, sr = torch.cos(roll), torch.sin(roll)
    cp, sp = torch.cos(pitch), torch.sin(pitch)
    cy, sy = torch.cos(yaw), torch.sin(yaw)
    row0 = torch.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1)
    row1 = torch.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1)
    row2 = torch.stack([-sp, cp * sr, cp * cr], -1)
    return torch.stack([row0, row1, row2], -2)


def quat_to_rotmat(quats: torch.Tensor, *, normalize: bool = True) -> torch.Tensor:
    """Rotation matrices [..., 3, 3] of quaternions [..., 4] (w, x, y, z), differentiable.

    Takes torch tensors only (it sits inside autograd graphs). normalize: divide by the norm
    first; False when the caller passes unit quaternions already.
    """
    q = quats / quats.norm(dim=-1, keepdim=True) if normalize else quats
    w, x, y, z = q.unbind(-1)
    rows = [
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ]
    return torch.stack(rows, dim=-1).reshape(q.shape[:-1] + (3, 3))


def pose6_to_c2w(pose) -> torch.Tensor:
    """Robot camera poses [..., 6] = (x, y, z, roll, pitch, yaw) to OpenCV c2w [..., 4, 4]."""
    pose = _float(pose, "pose", (6,))
    body = rotation_rpy(pose[..., 3], pose[..., 4], pose[..., 5])
    out = torch.zeros(pose.shape[:-1] + (4, 4), dtype=pose.dtype, device=pose.device)
    out[..., :3, :3] = body @ _BODY_FROM_CAMERA.to(pose)
    out[..., :3, 3] = pose[..., :3]
    out[..., 3, 3] = 1.0
    return out


def c2w_to_pose6(c2w) -> torch.Tensor:
    """Inverse of `pose6_to_c2w` (pitch in (-pi/2, pi/2)); returns [..., 6]."""
    c2w = _float(c2w, "c2w", (4, 4))
    body = c2w[..., :3, :3] @ _BODY_FROM_CAMERA.to(c2w).T
    pitch = torch.asin(torch.clamp(-body[..., 2, 0], -1.0, 1.0))
    roll = torch.atan2(body[..., 2, 1], body[..., 2, 2])
    yaw = torch.atan2(body[..., 1, 0], body[..., 0, 0])
    return torch.cat([c2w[..., :3, 3], torch.stack([roll, pitch, yaw], -1)], -1)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> torch.Tensor:
    """OpenCV c2w [..., 4, 4] of cameras at `eye` [..., 3] looking at `target` [..., 3].

    Raises ValueError when a view direction is parallel to `up` or eye equals target.
    """
    eye = _float(eye, "eye", (3,))
    target = _float(target, "target", (3,)).to(eye)
    up_vec = torch.as_tensor(up, dtype=eye.dtype, device=eye.device).expand_as(eye)
    forward = target - eye
    norm = forward.norm(dim=-1, keepdim=True)
    if bool((norm < 1e-9).any()):
        raise ValueError("look_at: eye and target coincide")
    forward = forward / norm
    right = torch.cross(forward, up_vec, dim=-1)
    right_norm = right.norm(dim=-1, keepdim=True)
    if bool((right_norm < 1e-9).any()):
        raise ValueError("look_at: view direction is parallel to up")
    right = right / right_norm
    down = torch.cross(forward, right, dim=-1)
    out = torch.zeros(eye.shape[:-1] + (4, 4), dtype=eye.dtype, device=eye.device)
    out[..., :3, 0] = right
    out[..., :3, 1] = down
    out[..., :3, 2] = forward
    out[..., :3, 3] = eye
    out[..., 3, 3] = 1.0
    return out


def project_points(K, w2c, points) -> tuple[torch.Tensor, torch.Tensor]:
    """Project world points [N, 3] with intrinsics K [3, 3] and world-to-camera w2c [4, 4].

    Returns (pixels [N, 2] as (x, y) image coordinates, depth [N] = camera-frame z).
    """
    K = _float(K, "K", (3, 3))
    w2c = _float(w2c, "w2c", (4, 4)).to(K)
    points = _float(points, "points", (3,)).to(K)
    cam = points @ w2c[:3, :3].T + w2c[:3, 3]
    z = cam[..., 2]
    pix = cam @ K.T
    return pix[..., :2] / pix[..., 2:3], z


def intrinsics_from_fov(fov_deg: float, width: int, height: int) -> torch.Tensor:
    """K [3, 3] float32 of a pinhole with horizontal field of view `fov_deg`, square pixels,
    principal point at the image centre (width / 2, height / 2)."""
    if not 0 < fov_deg < 180:
        raise ValueError(f"fov_deg: expected a value in (0, 180), got {fov_deg!r}")
    check_positive(width, "width")
    check_positive(height, "height")
    f = 0.5 * width / math.tan(math.radians(fov_deg) / 2)
    return torch.tensor([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]], dtype=torch.float32)
