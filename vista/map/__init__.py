"""VoxelMap: occupancy classes, per-voxel view directions, colour and relevance; rolling grid."""
