"""Rerun entity paths and timelines used across the project (the one place that names them).

The 3D view is rooted at WORLD (z up, metres). A camera entity holds the camera-to-world
transform and the pinhole; its images are children named RGB, DEPTH and LABELS so that Rerun
projects them into the 3D view and shows each in a 2D view.
"""

WORLD = "world"
SCENE = "world/scene"  # the simulated scene's mesh
CAMERA = "world/camera"  # the current capture / robot camera
CANDIDATES = "world/candidates"  # candidate camera poses of the planner
POINTS = "world/points"  # splat centres or any point cloud
VOXELS = "world/voxels"  # occupied voxel centres of the VoxelMap
TRAJECTORY = "world/trajectory"  # executed camera / robot path
PLAN = "world/plan"  # the planner's chosen trajectory
METRICS = "metrics"  # scalar time series (losses, gains, PSNR)

# Children of a camera entity.
RGB = "rgb"
DEPTH = "depth"
LABELS = "labels"

# Timelines.
TIME = "time"  # seconds (capture / simulation time)
STEP = "step"  # integer iteration / planning step


def camera_image(camera: str, kind: str) -> str:
    """Path of a camera's image entity, e.g. camera_image(CAMERA, RGB) == "world/camera/rgb"."""
    return f"{camera.rstrip('/')}/{kind}"
