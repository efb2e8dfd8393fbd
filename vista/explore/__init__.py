"""The closed-loop object search: sim -> stream -> splat + field -> map -> plan -> robot.

    from vista.explore import Episode, EpisodeConfig
    result = Episode(scene, "find the ladder", VistaPlanner(), EpisodeConfig(), seed=0).run()
    result.success, result.ttr, result.spl, result.detections

- episode.py: `Episode` (the loop in simulated time), config.py: `EpisodeConfig`,
  mapping.py: `OnlineMapper`, robot.py: the robot interface and `SimRobot`,
  truth.py: instances, goal region and SPL's shortest path, results.py: `EpisodeResult`, the
  JSON schema, results.json / results.md; study.py: the benchmark behind
  `python -m experiments.explore`, report.py: SR / TTR / SPL tables and plots, plots.py:
  trajectory.png. docs/explore.md has the protocol and the decisions.
"""

from vista.explore.config import EpisodeConfig
from vista.explore.episode import Episode
from vista.explore.mapping import MapUpdate, OnlineMapper
from vista.explore.results import EpisodeResult, read_episode, validate_episode, write_episode
from vista.explore.robot import EpisodeRobot, RobotState, SimRobot
from vista.explore.truth import SearchTruth

__all__ = [
    "Episode",
    "EpisodeConfig",
    "EpisodeResult",
    "EpisodeRobot",
    "MapUpdate",
    "OnlineMapper",
    "RobotState",
    "SearchTruth",
    "SimRobot",
    "read_episode",
    "validate_episode",
    "write_episode",
]
