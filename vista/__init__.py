"""VISTA: task-relevant robot exploration with online semantic Gaussian splatting, on Warp.

    import vista
    scene = vista.make_scene("easy", seed=0)                       # a simulated indoor scene
    result = vista.Episode(scene, "find the ladder", vista.VistaPlanner()).run()

The curated API (`__all__`, one name per stage; docs/library.md shows each with an example):
make_scene (sim), load_dataset (data), Cameras (the camera batch every stage takes),
GaussianModel, rasterize, Trainer (splat: model, render, train), OnlineMapper (online: stream
-> splat + field -> map), VoxelMap (map), trajectory_scores (score), VistaPlanner,
detect_targets (plan), Episode (explore), make_robot, read_bag, write_bag (robot, bags).
Everything else lives in its stage's sub-package, in the order data moves:
``vista.sim``, ``vista.data``, ``vista.splat``, ``vista.semantic``, ``vista.map``,
``vista.score``, ``vista.online``, ``vista.plan``, ``vista.explore``, ``vista.robot``,
``vista.viz``, ``vista.metrics``; the studies are ``vista.study.nbv`` and ``vista.study.explore``.

`import vista` stays cheap (no Warp, torch or numpy): each name, and each sub-package as an
attribute (`vista.sim`), is imported on first use.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"

# name -> the sub-package that exports it (its public home; the module inside may move).
_EXPORTS = {
    "make_scene": "vista.sim",
    "load_dataset": "vista.data",
    "Cameras": "vista.cameras",
    "GaussianModel": "vista.splat",
    "rasterize": "vista.splat",
    "Trainer": "vista.splat",
    "OnlineMapper": "vista.online",
    "VoxelMap": "vista.map",
    "trajectory_scores": "vista.score",
    "VistaPlanner": "vista.plan",
    "detect_targets": "vista.plan",
    "Episode": "vista.explore",
    "make_robot": "vista.robot",
    "read_bag": "vista.robot",
    "write_bag": "vista.robot",
}

# The sub-packages, reachable as attributes (`vista.sim.capture_frames`) without an import.
SUBPACKAGES = ("config", "sim", "data", "cameras", "splat", "semantic", "map", "score", "online", "plan", "explore",
               "robot", "viz", "metrics", "study", "geometry", "device", "labels")

__all__ = [
    "make_scene",
    "load_dataset",
    "Cameras",
    "GaussianModel",
    "rasterize",
    "Trainer",
    "OnlineMapper",
    "VoxelMap",
    "trajectory_scores",
    "VistaPlanner",
    "detect_targets",
    "Episode",
    "make_robot",
    "read_bag",
    "write_bag",
]

if TYPE_CHECKING:  # for readers, IDEs and type checkers: where each name comes from
    from vista.cameras import Cameras
    from vista.data import load_dataset
    from vista.explore import Episode
    from vista.map import VoxelMap
    from vista.online import OnlineMapper
    from vista.plan import VistaPlanner, detect_targets
    from vista.robot import make_robot, read_bag, write_bag
    from vista.score import trajectory_scores
    from vista.sim import make_scene
    from vista.splat import GaussianModel, Trainer, rasterize


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
    elif name in SUBPACKAGES:
        value = importlib.import_module(f"vista.{name}")
    else:
        raise AttributeError(f"module 'vista' has no attribute {name!r}; the public names are {__all__}")
    globals()[name] = value  # resolved once
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__, *SUBPACKAGES})
