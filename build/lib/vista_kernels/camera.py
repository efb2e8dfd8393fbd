"""Pinhole camera, pixel rays and pose helpers shared by every ray-based kernel.

Conventions (DESIGN.md): camera frame OpenCV (x right, y down, z forward); c2w is a 4x4
camera-to-world matrix; pixel (i, j) (row i, column j) is sampled at its centre
(j + 0.5, i + 0.5).
"""

import warp as wp


@wp.struct
class Pinhole:
    """Pinhole intrinsics in pixels, image size in pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int


@wp.func
def transform_point(m: wp.mat44, p: wp.vec3) -> wp.vec3:
    """Apply the rigid transform `m` to the point `p`."""
    return wp.vec3(
        m[0, 0] * p[0] + m[0, 1] * p[1] + m[0, 2] * p[2] + m[0, 3],
        m[1, 0] * p[0] + m[1, 1] * p[1] + m[1, 2] * p[2] + m[1, 3],
        m[2, 0] * p[0] + m[2, 1] * p[1] + m[2, 2] * p[2] + m[2, 3],
    )


@wp.func
def transform_vector(m: wp.mat44, v: wp.vec3) -> wp.vec3:
    """Apply the rotation part of `m` to the direction `v`."""
    return wp.vec3(
        m[0, 0] * v[0] + m[0, 1] * v[1] + m[0, 2] * v[2],
        m[1, 0] * v[0] + m[1, 1] * v[1] + m[1, 2] * v[2],
        m[2, 0] * v[0] + m[2, 1] * v[1] + m[2, 2] * v[2],
    )


@wp.func
def camera_position(c2w: wp.mat44) -> wp.vec3:
    """Camera centre in world coordinates."""
    return wp.vec3(c2w[0, 3], c2w[1, 3], c2w[2, 3])


@wp.func
def pixel_direction_camera(cam: Pinhole, px: float, py: float) -> wp.vec3:
    """Direction (unnormalised, z = 1) in the camera frame through image point (px, py)."""
    return wp.vec3((px - cam.cx) / cam.fx, (py - cam.cy) / cam.fy, 1.0)


@wp.func
def pixel_ray_world(cam: Pinhole, c2w: wp.mat44, row: int, col: int) -> wp.vec3:
    """Unit world-frame direction of the ray through the centre of pixel (row, col)."""
    d_cam = pixel_direction_camera(cam, float(col) + 0.5, float(row) + 0.5)
    return wp.normalize(transform_vector(c2w, d_cam))


@wp.func
def project_camera_point(cam: Pinhole, p_cam: wp.vec3) -> wp.vec2:
    """Image point (px, py) of a camera-frame point with p_cam.z > 0."""
    return wp.vec2(cam.fx * p_cam[0] / p_cam[2] + cam.cx, cam.fy * p_cam[1] / p_cam[2] + cam.cy)


@wp.func
def quat_wxyz_to_matrix(q: wp.vec4) -> wp.mat33:
    """Rotation matrix of the (not necessarily unit) quaternion q = (w, x, y, z)."""
    n = wp.normalize(q)
    w = n[0]
    x = n[1]
    y = n[2]
    z = n[3]
    return wp.mat33(
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
        2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
        2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y),
    )
