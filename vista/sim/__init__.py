"""Procedural indoor scenes, the Warp ray-cast RGB-D renderer and the planar robot model.

    scene = make_scene("hard", seed=0, target="sofa", distance="medium")
    frames = capture_frames(scene, num_frames=30, width=160, height=120, seed=0)  # list[PosedFrame]
    pool = candidate_poses(scene, 500, seed=0)                                   # c2w [500, 4, 4]
    cams = Cameras(intrinsics_from_fov(70.0, 640, 480), pool[:64], 640, 480)   # vista.cameras, vista.geometry
    views = scene.renderer().render(cams)                                        # rgb, depth, labels
    run = PathFollower(robot_for(scene), waypoints).run(scene.start_state, dt=0.1, scene=scene)
"""

from vista.sim.capture import candidate_poses, capture_frames, capture_poses, render_frames, robot_for, test_poses
from vista.labels import DEFAULT_LABELS, Label, LabelTable
from vista.sim.occupancy import OccupancyGrid
from vista.sim.render import DepthSensorModel, RenderedViews, Renderer, RenderSettings
from vista.sim.robot import PathFollower, RobotModel, Trajectory, step
from vista.sim.layout import PRESETS, SceneLayout, Target
from vista.sim.scene import Scene, make_scene

__all__ = [
    "DEFAULT_LABELS",
    "DepthSensorModel",
    "Label",
    "LabelTable",
    "OccupancyGrid",
    "PRESETS",
    "PathFollower",
    "RenderSettings",
    "RenderedViews",
    "Renderer",
    "RobotModel",
    "Scene",
    "SceneLayout",
    "Target",
    "Trajectory",
    "candidate_poses",
    "capture_frames",
    "capture_poses",
    "make_scene",
    "render_frames",
    "robot_for",
    "step",
    "test_poses",
]
