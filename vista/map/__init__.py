"""VoxelMap: occupancy classes, per-voxel view directions, colour and relevance; rolling grid;
PendingViews for the batch-aware gain; coverage of unobserved test pixels by a round's picks."""

from vista.map.coverage import UnobservedCoverage, unobserved_coverage
from vista.map.pending import PendingViews
from vista.map.voxel_map import FREE, OCCUPIED, UNOBSERVED, VoxelMap, VoxelRender

__all__ = ["FREE", "OCCUPIED", "UNOBSERVED", "PendingViews", "UnobservedCoverage", "VoxelMap", "VoxelRender",
           "unobserved_coverage"]
