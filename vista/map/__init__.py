"""VoxelMap: occupancy classes, per-voxel view directions, colour and relevance; rolling grid."""

from vista.map.voxel_map import FREE, OCCUPIED, UNOBSERVED, VoxelMap, VoxelRender, voxel_map_from_config

__all__ = ["FREE", "OCCUPIED", "UNOBSERVED", "VoxelMap", "VoxelRender", "voxel_map_from_config"]
