import numpy as np
import torch

from vista import geometry


def _random_rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_opengl_and_opencv_poses_project_to_same_pixel():
    rng = np.random.default_rng(0)
    K = np.array([[100.0, 0, 32], [0, 100.0, 24], [0, 0, 1]])
    c2w_gl = np.eye(4)
    c2w_gl[:3, :3] = _random_rotation(rng)
    c2w_gl[:3, 3] = rng.normal(size=3)
    # A point in front of the OpenGL camera (it looks down its -z).
    point = c2w_gl[:3, :3] @ np.array([0.3, -0.2, -2.0]) + c2w_gl[:3, 3]
    # Reference: project in OpenGL camera coordinates by hand (y up, -z forward).
    cam_gl = np.linalg.inv(c2w_gl) @ np.append(point, 1.0)
    expected = np.array([K[0, 0] * cam_gl[0] / -cam_gl[2] + K[0, 2], K[1, 1] * -cam_gl[1] / -cam_gl[2] + K[1, 2]])
    c2w_cv = geometry.opengl_to_opencv(c2w_gl)
    pixels, depth = geometry.project_points(K, geometry.invert_rigid(c2w_cv), point[None])
    np.testing.assert_allclose(pixels[0].numpy(), expected, atol=1e-4)
    np.testing.assert_allclose(depth.numpy(), [2.0], atol=1e-5)


def test_ned_enu_round_trip():
    xyz = torch.randn(10, 3)
    ned = geometry.enu_to_ned(xyz)
    # East in ENU (x) is the NED y axis; up is -z down.
    torch.testing.assert_close(ned[:, 1], xyz[:, 0])
    torch.testing.assert_close(ned[:, 2], -xyz[:, 2])
    torch.testing.assert_close(geometry.ned_to_enu(ned), xyz)


def test_pose6_round_trip_and_camera_axes():
    pose = torch.tensor([[1.0, 2.0, 0.5, 0.1, -0.2, 0.7], [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]])
    c2w = geometry.pose6_to_c2w(pose)
    torch.testing.assert_close(geometry.c2w_to_pose6(c2w), pose, atol=1e-5, rtol=0)
    # Zero attitude: the camera looks along world +x, its image x axis points to world -y.
    torch.testing.assert_close(c2w[1, :3, 2], torch.tensor([1.0, 0.0, 0.0]))
    torch.testing.assert_close(c2w[1, :3, 0], torch.tensor([0.0, -1.0, 0.0]))
    # Positive pitch tips the optical axis down (negative z).
    pitched = geometry.pose6_to_c2w(torch.tensor([0.0, 0, 0, 0, 0.3, 0]))
    assert pitched[2, 2] < 0


def test_look_at_points_optical_axis_at_target():
    c2w = geometry.look_at(torch.tensor([1.0, 1.0, 1.0]), torch.tensor([3.0, 2.0, 0.5]))
    forward = torch.tensor([2.0, 1.0, -0.5])
    torch.testing.assert_close(c2w[:3, 2], forward / forward.norm())
    assert abs(float(torch.linalg.det(c2w[:3, :3])) - 1.0) < 1e-5
