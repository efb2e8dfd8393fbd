"""The closed-loop object search: sim -> stream -> splat + field -> map -> plan -> robot.

    from vista.explore import Episode, EpisodeConfig
    result = Episode(scene, "find the ladder", VistaPlanner(), EpisodeConfig(), seed=0).run()
    result.success, result.ttr, result.spl, result.detections

    episode = Episode(scene, "find the ladder", VistaPlanner(), EpisodeConfig(), seed=0)
    state = episode.step()            # one step of sim.dt: state.pose, state.t, state.voxel_map, state.plan

- episode.py: `Episode` (the loop on the robot's clock, steppable; the robot is a vista.robot
  RobotInterface), state.py: `EpisodeState` / `EpisodeClock` (what a step changes) and
  `EpisodeResult` (what it reports), observers.py: `EpisodeObserver` (hooks at fixed points of a
  step) and `SearchEvaluation` (room entry, closest approach, the perception trace, SPL),
  config.py: `EpisodeConfig`, mapping.py: `episode_mapper` (the episode's vista.online
  OnlineMapper) and `episode_encoders`, truth.py: instances, goal region and SPL's shortest path,
  trace.py: the perception trace (where the target was lost), recording.py: run.rrd,
  methods.py: the methods' Hydra `_target_`s, text_cache.py: cached text embeddings.
The study around it (`python -m experiments.explore`: run directories, results.json, the report
and plots) is vista.study.explore. docs/explore.md has the protocol and the decisions.
"""

from vista.explore.config import EpisodeConfig
from vista.explore.episode import Episode
from vista.explore.mapping import episode_encoders, episode_mapper
from vista.explore.observers import EpisodeObserver, SearchEvaluation
from vista.explore.state import EpisodeClock, EpisodeResult, EpisodeState
from vista.explore.truth import SearchTruth
from vista.online import MapUpdate, OnlineMapper

__all__ = [
    "Episode",
    "EpisodeClock",
    "EpisodeConfig",
    "EpisodeObserver",
    "EpisodeResult",
    "EpisodeState",
    "MapUpdate",
    "OnlineMapper",
    "SearchEvaluation",
    "SearchTruth",
    "episode_encoders",
    "episode_mapper",
]
