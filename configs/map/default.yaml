# The online map: the rolling VoxelMap that vista.online.OnlineMapper rebuilds from the splat's
# snapshot at every update, for the object-search episode (configs/explore/explore.yaml) and the
# bag replay (configs/replay.yaml). Every parameter and its default is a field of
# vista.online.MapConfig (voxel_size, extent, z_low, min_opacity, pixel_stride, max_cameras, far,
# max_directions, observed_depth_tolerance); this file starts from them and presets change them (map.voxel_size=0.2).
# The next-best-view study's VistaScorer has its own parameters in configs/method/vista.yaml.
defaults:
  - /schema/map@_here_
  - _self_
