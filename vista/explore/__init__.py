"""The closed-loop object search: sim -> stream -> splat + field -> map -> plan -> robot.

    from vista.explore import Episode, EpisodeConfig
    result = Episode(scene, "find the ladder", VistaPlanner(), EpisodeConfig(), seed=0).run()
    result.success, result.ttr, result.spl, result.detections

- episode.py: `Episode` (the loop on the robot's clock; the robot is a vista.robot
  RobotInterface), config.py: `EpisodeConfig`, mapping.py: `episode_mapper` (the episode's
  vista.online OnlineMapper) and `episode_encoders`, truth.py: instances, goal region and SPL's
  shortest path, results.py: `EpisodeResult`, its JSON
  schema and the run's results.json, methods.py: the methods' `_target_`s, study.py: the
  benchmark behind `python -m experiments.explore`, report.py: SR / TTR / SPL and perception
  tables, trace.py: the perception trace (where the target was lost), plots.py: trajectory.png,
  perception.png and the SR plot, recording.py: run.rrd, text_cache.py: cached text embeddings.
  docs/explore.md has the protocol and the decisions.
"""

from vista.explore.config import EpisodeConfig
from vista.explore.episode import Episode
from vista.explore.mapping import episode_encoders, episode_mapper
from vista.explore.results import EpisodeResult, Results, read_episodes, validate_episode, validate_results
from vista.explore.truth import SearchTruth
from vista.online import MapUpdate, OnlineMapper

__all__ = [
    "Episode",
    "EpisodeConfig",
    "EpisodeResult",
    "MapUpdate",
    "OnlineMapper",
    "Results",
    "SearchTruth",
    "episode_encoders",
    "episode_mapper",
    "read_episodes",
    "validate_episode",
    "validate_results",
]
