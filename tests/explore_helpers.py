"""Shared pieces of the explore tests: small scenes, the tiny study config, maps from rendered depth."""

from __future__ import annotations

import functools

import numpy as np
import torch

TINY = ["+preset=tiny", "log.rerun=false", "device=cpu", "scene=easy", "scene.layout.distance=close"]


@functools.cache
def scene(name: str = "easy", seed: int = 0, target: str = "ladder", distance: str = "close", rooms=(2, 1)):
    """A small generated scene with the study's layout (configs/explore/explore.yaml), cached."""
    from vista.sim import make_scene

    return make_scene(name, seed=seed, target=target, distance=distance, rooms=tuple(rooms), room_size=(4.0, 4.0),
                      door_width=1.2)


def tiny_config(*overrides: str):
    """The explore config composed as the entry point does, with the tiny preset."""
    from vista.study.explore import compose

    return compose([*TINY, *overrides])


def truth_map(scene, states, *, width: int = 32, height: int = 24, voxel_size: float = 0.1, relevant_label=None):
    """A VoxelMap built from exact rendered depth at robot states [N, 3] (no splat): the points
    are the back-projected pixels, the cameras the rendered views; relevance 1 on voxels holding
    points of `relevant_label`, else 0."""
    from vista.cameras import Cameras
    from vista.geometry import intrinsics_from_fov
    from vista.map.voxel_map import VoxelMap
    from vista.sim import robot_for
    from vista.splat.model import backproject_depth

    model = robot_for(scene)
    K = intrinsics_from_fov(70.0, width, height)
    c2w = model.camera_c2w(torch.as_tensor(np.asarray(states), dtype=torch.float32))
    views = scene.renderer("cpu").render(Cameras(K, c2w, width, height))
    points, labels = [], []
    for b in range(c2w.shape[0]):  # a few test views
        xyz, index = backproject_depth(views.depth[b], K, c2w[b])
        points.append(xyz)
        labels.append(views.labels[b].reshape(-1)[index])
    points, labels = torch.cat(points), torch.cat(labels)
    lower, upper = scene.bounds
    lo = [float(lower[0]) - 0.2, float(lower[1]) - 0.2, -0.1]
    hi = [float(upper[0]) + 0.2, float(upper[1]) + 0.2, 2.3]
    vmap = VoxelMap(lo, hi, voxel_size, device="cpu")
    vmap.integrate_points(points, torch.full_like(points, 0.5))
    vmap.integrate_cameras(Cameras(K, c2w, width, height))
    if relevant_label is not None:
        from vista.semantic.relevance import voxel_relevance_from_points

        voxel_relevance_from_points(vmap, points, (labels == relevant_label).float())
    return vmap


def room_states(scene, count: int = 8) -> np.ndarray:
    """[rooms * count, 3] states turning on the spot at the most open free cell of every room."""
    grid = scene.occupancy()
    centres = grid.cell_centres()
    states = []
    for lower, upper in scene.rooms.numpy().astype(np.float64):
        inside = np.all((centres > lower + 0.5) & (centres < upper - 0.5), axis=-1)
        score = np.where(inside, grid.clearance, -np.inf)
        iy, ix = np.unravel_index(np.argmax(score), score.shape)
        yaw = np.linspace(0.0, 2 * np.pi, count, endpoint=False)
        states.append(np.stack([np.full(count, centres[iy, ix, 0]), np.full(count, centres[iy, ix, 1]), yaw], 1))
    return np.concatenate(states)


def turn_states(scene, count: int = 8) -> np.ndarray:
    """[count, 3] states turning on the spot at the scene's start."""
    s0 = scene.start_state.numpy().astype(np.float64)
    yaw = s0[2] + np.linspace(0.0, 2 * np.pi, count, endpoint=False)
    return np.stack([np.full(count, s0[0]), np.full(count, s0[1]), yaw], axis=1)


def record(**fields) -> dict:
    """A schema-valid episode record (a failed one unless `fields` say otherwise)."""
    base = {"episode": "x", "complete": True, "method": "x", "params": {}, "query": "find the ladder",
            "target": "ladder", "seed": 0, "device": "cpu", "success": False, "failure": "timeout", "ttr": None,
            "end_time": 40.0, "spl": 0.0, "path_length": 5.0, "shortest_path": 3.0, "target_instances": 1,
            "found": None, "detections": [], "replans": [], "planner_errors": [], "collisions": 0, "frames": 1,
            "train_steps": 1, "gaussians": 1, "init_time": 0.0, "budget": 40.0, "wall_seconds": 10.0,
            "real_time_factor": 4.0,
            "wall_breakdown": {"render": 0.0, "train": 5.0, "map": 2.0, "detect": 1.0, "plan": 1.0, "robot": 1.0},
            "target_room_entry": None, "min_target_distance": 1.0,
            "trajectory": {"time": [0.0], "x": [0.0], "y": [0.0], "yaw": [0.0]}, "robot": "sim", "config": {},
            "notes": [], "trace": trace(),
            "scene": {"name": "easy", "seed": 0, "layout": {}, "target": "ladder", "distance_class": "close",
                      "start": [0.0, 0.0, 0.0]}}
    scene = fields.pop("scene", None)
    base.update(fields)
    if scene:
        base["scene"] = {**base["scene"], **scene}
    if base["success"]:
        base.setdefault("found", None)
        base["failure"] = None
        if base["found"] is None:
            base["found"] = detection(time=base["ttr"])
    return base


def detection(rule=None, **fields) -> dict:
    """A schema-valid detection record (confirmed and correct unless `fields` say otherwise).
    With `rule` (a vista.plan DetectConfig), `confirmed` and `failed` follow its values under it."""
    base = {"time": 1.0, "update": 0, "centroid": [1.0, 1.0, 0.5], "lower": [0.9, 0.9, 0.0], "upper": [1.1, 1.1, 1.0],
            "voxel_count": 10, "mean_relevance": 0.8, "max_relevance": 0.9, "view_bins": 3, "confirmed": True,
            "failed": [], "distance": 0.2, "correct": True, "observed_relevance": 0.9, "observations": 20.0}
    base.update(fields)
    if rule is not None:
        from vista.plan import failed_rules

        base["failed"] = list(failed_rules(base, rule))
        base["confirmed"] = not base["failed"]
    return base


def replan(time: float, target_voxels: int = 0, **fields) -> dict:
    """A schema-valid replan record at `time` with `target_voxels` on the target."""
    base = {"index": 0, "time": float(time), "planned": True, "map_seconds": 0.1, "detect_seconds": 0.01,
            "gaussians": 100, "occupied": 50, "detections": 0, "target_voxels": int(target_voxels),
            "target_relevance": 0.5 if target_voxels else None, "target_max_relevance": 0.6 if target_voxels else None,
            "target_view_sectors": 1 if target_voxels else 0, "other_relevance_p99": 0.4}
    base.update(fields)
    return base


def trace(pixels=(), times=None, min_pixels: int = 4) -> dict:
    """A schema-valid `trace` with per-frame target pixel counts (frames every 0.5 s unless `times`);
    its events are left for vista.explore.trace.events to recompute (all None here)."""
    times = [0.5 * i for i in range(len(pixels))] if times is None else list(times)
    return {"min_pixels": min_pixels, "label_ids": [5], "frames": {"time": times, "target_pixels": list(pixels)},
            "events": {"first_pixels": None, "first_voxels": None, "first_detection": None, "confirmation": None}}


def write_record(folder, *records: dict, schema: str | None = None) -> None:
    """A run directory's results.json holding `records` (the layout vista.study.explore.run writes),
    of the current schema unless `schema` names an earlier one."""
    from vista.study.explore import SCHEMA
    from vista.study.results import write_json

    folder.mkdir(parents=True, exist_ok=True)
    write_json(folder / "results.json", {"schema": schema or SCHEMA, "code": None, "device": "cpu", "protocol": {},
                                         "complete": True, "trials": list(records)})
