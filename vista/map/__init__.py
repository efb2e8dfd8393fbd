"""VoxelMap: occupancy classes, per-voxel view directions, colour and relevance; traversal
(first hits, ray walks); rolling grid; coverage of unobserved test pixels by a round's picks.
The gains evaluated on the map are vista.score."""

from vista.map.coverage import UnobservedCoverage, unobserved_coverage
from vista.map.voxel_map import FREE, OCCUPIED, UNOBSERVED, VoxelMap

__all__ = ["FREE", "OCCUPIED", "UNOBSERVED", "UnobservedCoverage", "VoxelMap", "unobserved_coverage"]
