"""The online mapper: stream -> splat + semantic field -> VoxelMap -> relevance, the map that
detection and planning read; used by the episode (vista.explore) and the bag replay
(vista.robot.replay). Also the perception ladder's oracle rungs (the simulator's truth).

    from vista.online import MapConfig, OnlineMapper
    mapper = OnlineMapper(MapConfig(), streaming_config, center=(x, y), device="cpu", seed=0, ...)

- config.py: `MapConfig` (configs/map/default.yaml), `PERCEPTIONS`; mapper.py: `OnlineMapper`,
  `MapUpdate`; observations.py: `ObservedRelevance` (what the camera saw the query in, the
  stopping rule's evidence); oracle.py: `CapturedSurfaces`, `label_relevance`.
"""

from vista.online.config import PERCEPTIONS, MapConfig, check_perception
from vista.online.mapper import MapUpdate, OnlineMapper
from vista.online.observations import ObservedRelevance
from vista.online.oracle import CapturedSurfaces, label_relevance

__all__ = ["PERCEPTIONS", "CapturedSurfaces", "MapConfig", "MapUpdate", "ObservedRelevance", "OnlineMapper",
           "check_perception", "label_relevance"]
