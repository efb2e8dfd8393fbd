"""Scripted captures and pose pools of a scene for the other stages.

- `capture_frames`: a tour from the start pose through every room (shortest collision-free
  legs through the most open cell of each quadrant of each room, nearest first), sampled
  at `num_frames` poses evenly spaced along the path. The camera is at the robot's camera
  height (+-0.1 m jitter) and looks towards the centre of the room it is in (along the path
  within 0.6 m of the centre) plus a sinusoidal sweep of +-50 degrees (period 8 frames, random
  phase) with +-0.1 rad of pitch jitter, so each region is seen from several directions, as a
  splat needs, rather than the nearest wall. Timestamps are the time a robot at the
  default limits needs for each leg: max(distance / max_speed, turn / max_yaw_rate).
- `candidate_poses` / `test_poses`: cameras spread over the reachable free space (free cells of
  the occupancy grid connected to the start), jittered within their cell, with uniform random
  headings. Candidates use cells with (ix + iy) even, test poses cells with (ix + iy) odd, so
  the two pools never share a position whatever their sizes and seeds.
- `render_frames`: any poses to PosedFrames (CPU tensors, as vista.data.PosedFrame stores them).
"""

from __future__ import annotations

import numpy as np
import torch

from vista import device as vista_device
from vista.cameras import Cameras
from vista.data.frame import PosedFrame
from vista.geometry import intrinsics_from_fov, pose6_to_c2w
from vista.sim.render import DepthSensorModel
from vista.sim.robot import RobotModel, wrap_angle

_CHUNK = 64  # views per launch: bounds the output buffers of long captures


def robot_for(scene) -> RobotModel:
    """The robot a scene was generated for (its radius and camera height)."""
    return RobotModel(radius=scene.layout.robot_radius, camera_height=scene.layout.camera_height)


def _anchor(grid, lower: np.ndarray, upper: np.ndarray, reachable: np.ndarray):
    """The reachable free cell inside [lower, upper] that is most open (clearance capped at 0.8 m),
    nearest the box centre among equally open ones; None if there is none."""
    centres = grid.cell_centres()
    inside = (centres[..., 0] > lower[0]) & (centres[..., 0] < upper[0])
    inside &= (centres[..., 1] > lower[1]) & (centres[..., 1] < upper[1])
    mask = inside & reachable
    if not mask.any():
        return None
    centre = 0.5 * (lower + upper)
    score = np.minimum(grid.clearance, 0.8) - 0.05 * np.linalg.norm(centres - centre, axis=-1)
    score = np.where(mask, score, -np.inf)
    iy, ix = np.unravel_index(np.argmax(score), score.shape)
    return centres[iy, ix]


def tour_path(scene) -> np.ndarray:
    """Waypoints [K, 2] of the scripted tour: from the start through one anchor per quadrant of
    every room (the quadrant's most open reachable cell), always to the nearest remaining anchor
    by path length, along shortest collision-free paths."""
    grid = scene.occupancy()
    start = scene.start_state[:2].numpy().astype(np.float64)
    reachable = np.isfinite(grid.geodesic(start))
    anchors = []
    for lower, upper in scene.rooms.numpy().astype(np.float64):
        middle = 0.5 * (lower + upper)
        for qx in (0, 1):
            for qy in (0, 1):
                lo = np.array([(lower[0], middle[0])[qx], (lower[1], middle[1])[qy]])
                hi = np.array([(middle[0], upper[0])[qx], (middle[1], upper[1])[qy]])
                anchor = _anchor(grid, lo, hi, reachable)
                if anchor is not None:
                    anchors.append(anchor)
    path = [start[None]]
    here = start
    while anchors:
        dist = grid.geodesic(here)
        lengths = []
        for anchor in anchors:
            iy, ix, _ = grid.to_cell(anchor[None])
            lengths.append(dist[iy[0], ix[0]])
        nxt = anchors.pop(int(np.argmin(lengths)))
        if np.linalg.norm(nxt - here) > 1e-9:
            path.append(grid.shortest_path(here, nxt)[1:])
        here = nxt
    return np.concatenate(path)


def capture_poses(scene, num_frames: int, seed: int, model: RobotModel | None = None):
    """(c2w [N, 4, 4] float32 OpenCV, timestamps [N] float64 seconds) of the scripted capture."""
    if isinstance(num_frames, bool) or not isinstance(num_frames, (int, np.integer)) or num_frames < 1:
        raise ValueError(f"num_frames: expected a positive int, got {num_frames!r}")
    model = model or robot_for(scene)
    rng = np.random.default_rng([int(seed), 0xCAB])
    path = tour_path(scene)
    segment = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(segment)])
    total = arc[-1]
    s = np.linspace(0.0, total, num_frames)
    xy = np.stack([np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])], axis=1)
    look = 0.3
    ahead = np.stack([np.interp(s + look, arc, path[:, 0]), np.interp(s + look, arc, path[:, 1])], axis=1)
    behind = np.stack([np.interp(s - look, arc, path[:, 0]), np.interp(s - look, arc, path[:, 1])], axis=1)
    tangent = ahead - behind
    heading = np.where(np.linalg.norm(tangent, axis=1) > 1e-6, np.arctan2(tangent[:, 1], tangent[:, 0]),
                       float(scene.start_state[2]))
    heading[0] = float(scene.start_state[2]) if total < 1e-6 else heading[0]
    # Away from the room centre, look towards it (a camera at a quadrant anchor then sees most of
    # its room instead of the nearest wall); near the centre, along the path.
    rooms = scene.rooms.numpy().astype(np.float64)
    inside = ((xy[:, None] > rooms[None, :, 0]) & (xy[:, None] < rooms[None, :, 1])).all(-1)
    centre = rooms.mean(1)[np.argmax(inside, axis=1)]
    to_centre = centre - xy
    far = inside.any(1) & (np.linalg.norm(to_centre, axis=1) > 0.6)
    heading = np.where(far, np.arctan2(to_centre[:, 1], to_centre[:, 0]), heading)
    phase = rng.uniform(0.0, 2 * np.pi)
    k = np.arange(num_frames)
    yaw = heading + np.radians(50.0) * np.sin(2 * np.pi * k / 8.0 + phase)
    height = model.camera_height + rng.uniform(-0.1, 0.1, num_frames)
    pitch = model.camera_pitch + rng.uniform(-0.1, 0.1, num_frames)
    pose = np.stack([xy[:, 0], xy[:, 1], height, np.zeros(num_frames), pitch, yaw], axis=1)
    c2w = pose6_to_c2w(torch.from_numpy(pose)).float()
    turn = np.abs(wrap_angle(torch.from_numpy(np.diff(yaw))).numpy())
    dt = np.maximum(np.diff(s) / model.max_speed, turn / model.max_yaw_rate)
    timestamps = np.concatenate([[0.0], np.cumsum(dt)])
    return c2w, timestamps


def render_frames(scene, cameras: Cameras, device=None, *, timestamps=None,
                  depth_sensor: DepthSensorModel | None = None, prefix: str = "frame") -> list[PosedFrame]:
    """Render N cameras (vista.cameras.Cameras) into N PosedFrames (CPU tensors).

    timestamps: [N] seconds (default 0, 1, 2, ...). Frame names are f"{prefix}_{index:05d}".
    """
    device = vista_device.resolve(device)
    if not isinstance(cameras, Cameras):
        raise ValueError(f"cameras: expected a vista.cameras.Cameras, got {type(cameras).__name__}")
    K, c2w = cameras.K.cpu(), cameras.c2w.cpu()
    count = len(cameras)
    if timestamps is None:
        timestamps = np.arange(count, dtype=np.float64)
    timestamps = np.asarray(timestamps, dtype=np.float64).reshape(-1)
    if len(timestamps) != count:
        raise ValueError(f"timestamps: expected {count} values, got {len(timestamps)}")
    renderer = scene.renderer(device) if depth_sensor is None else scene.renderer(device, depth_sensor=depth_sensor)
    frames = []
    for start in range(0, count, _CHUNK):
        views = renderer.render(cameras[start:start + _CHUNK])
        rgb, depth, labels = views.rgb.cpu(), views.depth.cpu(), views.labels.cpu()
        for b in range(rgb.shape[0]):
            index = start + b
            frames.append(PosedFrame(rgb=rgb[b], K=K.clone(), c2w=c2w[index].cpu().clone(), depth=depth[b],
                                     timestamp=float(timestamps[index]), labels=labels[b], name=f"{prefix}_{index:05d}"))
    return frames


def capture_frames(scene, *, num_frames: int = 30, width: int = 160, height: int = 120, fov_deg: float = 70.0,
                   seed: int = 0, device=None, model: RobotModel | None = None,
                   depth_sensor: DepthSensorModel | None = None) -> list[PosedFrame]:
    """The scripted capture of `scene` (see the module docstring) as PosedFrames with rgb, depth, labels."""
    c2w, timestamps = capture_poses(scene, num_frames, seed, model)
    return render_frames(scene, Cameras(intrinsics_from_fov(fov_deg, width, height), c2w, width, height), device,
                         timestamps=timestamps, depth_sensor=depth_sensor)


def _pool(scene, count: int, seed: int, parity: int, stream: int, device, model) -> torch.Tensor:
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
        raise ValueError(f"count: expected an int >= 0, got {count!r}")
    device = vista_device.resolve(device)
    model = model or robot_for(scene)
    grid = scene.occupancy()
    reachable = np.isfinite(grid.geodesic(scene.start_state[:2].numpy().astype(np.float64)))
    iy, ix = np.nonzero(reachable & grid.free)
    keep = (iy + ix) % 2 == parity
    iy, ix = iy[keep], ix[keep]
    if len(iy) == 0:
        raise ValueError(f"scene {scene.name!r}: no reachable free cell to place poses in")
    rng = np.random.default_rng([int(seed), stream])
    pick = rng.choice(len(iy), size=count, replace=count > len(iy))
    centres = grid.cell_centres()[iy[pick], ix[pick]]
    xy = centres + rng.uniform(-0.4, 0.4, (count, 2)) * grid.resolution
    yaw = rng.uniform(-np.pi, np.pi, count)
    states = torch.from_numpy(np.concatenate([xy, yaw[:, None]], axis=1)).float()
    return model.camera_c2w(states).to(device)


def candidate_poses(scene, count: int, seed: int, *, device=None, model: RobotModel | None = None) -> torch.Tensor:
    """Next-best-view candidate cameras c2w [count, 4, 4] (OpenCV) spread over reachable free space."""
    return _pool(scene, count, seed, 0, 0xC4, device, model)


def test_poses(scene, count: int, seed: int, *, device=None, model: RobotModel | None = None) -> torch.Tensor:
    """Evaluation cameras c2w [count, 4, 4], never at a candidate's position (disjoint cells)."""
    return _pool(scene, count, seed, 1, 0x7E, device, model)


test_poses.__test__ = False  # not a pytest test when imported into a test module
