"""The NBV study's data: the candidate pool, the fixed test views, the initial views and points.

    views = load_views(cfg, device)   # Views(scene, pool, test, bounds, points)
    initial = initial_indices(cfg, views.pool, seed)
    batch = camera_batch(frames)      # one vista.cameras.Cameras (one camera model), or a clear error

Decisions:
- Candidate pool: the dataset's training split (blender: train; nerfstudio: its
  train_filenames, else every frame but every 8th; sim: `data.pool_size` generated candidate
  poses); test views: the test split (or `data.test_size` simulated poses), at most
  `data.max_test`, evenly spaced. The pool and test set of a simulated scene belong to the scene
  (`data.scene_seed`), not to the trial's seed: every seed draws from the same pool and is scored
  on the same views.
- Depth: under `data.use_depth` (default true) a pool frame that carries depth keeps it, the
  simulator's and an RGB-D folder's (nerfstudio `depth_file_path`, as `experiments.capture` and
  robot captures write) alike, so an RGB-D folder trains as the simulated scenes do: depth
  initialisation, depth loss, growth (`vista.data.with_depth`). RGB-only folders (lego, fox) carry
  none and run the authors' RGB protocol. Test views are RGB only. When a folder also names SfM
  points, the splat starts from those (below); depth still drives the loss and the growth.
- A nerfstudio folder whose transforms.json names `ply_file_path` (COLMAP / SfM points, as
  `ns-process-data` writes) gives the initial splat those points (`dataset.points: true`, the
  default), as the authors' splats start from SfM points; without it an RGB-only splat starts
  from random points in the cameras' box. The points come from every image of the capture, pool
  and test views included, so they tell every method the same about geometry it has not seen:
  fair between methods, and said here because it is not the strict few-view protocol
  (`dataset.points=false` is).
- One camera model per pool: the scorers take a `vista.cameras.Cameras` (one K for all of its
  cameras), and VISTA's map traverses every training ray with one K per launch. A pool whose
  frames have different intrinsics or image sizes is refused with the frames named.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import pathlib

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from vista.study.nbv.config import dataset_kind, dataset_path, dataset_tag

log = logging.getLogger(__name__)


@dataclasses.dataclass
class Views:
    """The candidate pool and the fixed test views of one scene (PosedFrames, CPU tensors).

    Attributes:
        scene: the scene tag ("sim_default_0", "blender_lego").
        pool, test: PosedFrame lists.
        bounds: ([3], [3]) world box of a simulated scene, else None.
        points: (points [N, 3], colours [N, 3] or None) to initialise the splat from, else None.
    """

    scene: str
    pool: list
    test: list
    bounds: tuple | None = None
    points: tuple | None = None


def evenly(items: list, count) -> list:
    """At most `count` items, evenly spaced over the list (all of them for None)."""
    if count is None or count >= len(items):
        return list(items)
    index = np.linspace(0, len(items) - 1, int(count)).round().astype(int)
    return [items[i] for i in index]


def load_views(cfg: DictConfig, device: str) -> Views:
    """Pool and test frames of the configured dataset (module docstring)."""
    if dataset_kind(cfg) == "sim":
        return simulated_views(cfg, device)
    return folder_views(cfg)


def folder_views(cfg: DictConfig) -> Views:
    from vista.data.datasets import load_dataset, with_depth

    kind, path, d = dataset_kind(cfg), dataset_path(cfg), cfg.data
    background = tuple(cfg.dataset.background)
    pool = load_dataset(path, split="train", downscale=int(d.downscale), background=background)
    test = load_dataset(path, split="test", downscale=int(d.downscale), background=background)
    pool = with_depth(pool, d.use_depth, name=f"{path} (pool)")
    test = with_depth(test, False)
    points = initial_points(path) if cfg.dataset.get("points", False) else None
    return Views(dataset_tag(kind, path=path), evenly(pool, d.max_pool), evenly(test, d.max_test), None, points)


def initial_points(folder: str | pathlib.Path) -> tuple | None:
    """The SfM points a nerfstudio folder names in transforms.json's `ply_file_path`, or None."""
    from vista.data.pointcloud import read_point_ply

    folder = pathlib.Path(folder)
    transforms = folder / "transforms.json" if folder.is_dir() else folder
    if not transforms.is_file():
        return None
    name = json.loads(transforms.read_text()).get("ply_file_path")
    if not name:
        return None
    points, colors = read_point_ply(transforms.parent / name)
    if points.shape[0] == 0:
        raise ValueError(f"dataset: {transforms.parent / name} (ply_file_path) holds no points")
    log.info("initial splat from %d points of %s", points.shape[0], transforms.parent / name)
    return points, colors


def simulated_views(cfg: DictConfig, device: str) -> Views:
    from vista.data.datasets import with_depth
    from vista.cameras import Cameras
    from vista.geometry import intrinsics_from_fov
    from vista.sim.capture import candidate_poses, render_frames, test_poses
    from vista.sim.scene import make_scene

    d = cfg.data
    name = str(cfg.scene.name)
    layout = OmegaConf.to_container(cfg.scene.get("layout") or {}, resolve=True)
    scene_seed = int(d.scene_seed)
    scene = make_scene(name, seed=scene_seed, **layout)
    K = intrinsics_from_fov(float(d.fov_deg), int(d.width), int(d.height))
    pool_c2w = candidate_poses(scene, int(d.pool_size), seed=scene_seed)
    test_c2w = test_poses(scene, int(d.test_size), seed=scene_seed)
    pool = render_frames(scene, Cameras(K, pool_c2w, int(d.width), int(d.height)), device=device, prefix="pool")
    test = render_frames(scene, Cameras(K, test_c2w, int(d.width), int(d.height)), device=device, prefix="test")
    pool = with_depth(pool, d.use_depth, name=f"scene {name} (pool)")
    test = with_depth(test, False)
    lower, upper = scene.bounds
    bounds = (lower.double().cpu().numpy(), upper.double().cpu().numpy())
    return Views(dataset_tag("sim", name, scene_seed=scene_seed), list(pool), evenly(list(test), d.max_test), bounds)


def initial_indices(cfg: DictConfig, pool: list, seed: int) -> list[int]:
    """The initial training views (pool indices), identical for every method of a seed."""
    count = int(cfg.protocol.initial_views)
    needed = count + int(cfg.protocol.rounds) * int(cfg.protocol.views_per_round)
    if needed > len(pool):
        raise ValueError(
            f"data: the pool has {len(pool)} views but the protocol needs {needed} "
            f"(initial_views={count} + rounds x views_per_round); enlarge the pool or shrink the protocol"
        )
    mode = cfg.protocol.initial
    if mode == "first":
        return list(range(count))
    if mode == "random":
        return sorted(np.random.default_rng(seed).choice(len(pool), size=count, replace=False).tolist())
    from vista.score.base import ScoringState
    from vista.score.simple import UniformScorer

    batch = camera_batch(pool)
    empty = batch.with_poses(torch.zeros(0, 4, 4))
    return UniformScorer().select(ScoringState(None, empty), batch, count)


def camera_batch(frames: list):
    """The frames' cameras as one vista.cameras.Cameras (K of the first frame; the others' K equal
    within rtol 1e-4, atol 1e-3 px); ValueError naming two frames whose cameras differ."""
    from vista.cameras import Cameras

    first = frames[0]
    for frame in frames[1:]:
        if (frame.width, frame.height) != (first.width, first.height) or not torch.allclose(frame.K, first.K, rtol=1e-4, atol=1e-3):
            raise ValueError(
                f"data: frames {first.name!r} ({first.width}x{first.height}, fx={float(first.K[0, 0]):.2f}, "
                f"fy={float(first.K[1, 1]):.2f}, cx={float(first.K[0, 2]):.2f}, cy={float(first.K[1, 2]):.2f}) and "
                f"{frame.name!r} ({frame.width}x{frame.height}, fx={float(frame.K[0, 0]):.2f}, fy={float(frame.K[1, 1]):.2f}, "
                f"cx={float(frame.K[0, 2]):.2f}, cy={float(frame.K[1, 2]):.2f}) have different cameras. The scorers "
                "take one pinhole model per batch (vista.cameras.Cameras) and VISTA's map traverses the training "
                "rays with one K per launch, so a pool must share one camera: resample the images to one camera "
                "model, or keep the frames of one camera in the folder's train_filenames / test_filenames")
    return Cameras(first.K, torch.stack([f.c2w for f in frames]), first.width, first.height)
