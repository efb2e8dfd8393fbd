# The online map (vista.online.MapConfig; these are its defaults, checked by a test): the rolling
# VoxelMap that vista.online.OnlineMapper rebuilds from the splat's snapshot at every update, for
# the object-search episode (configs/explore/explore.yaml) and the bag replay (configs/replay.yaml).
# The next-best-view study's VistaScorer has its own parameters in configs/method/vista.yaml.
voxel_size: 0.1               # m, cube side
extent: [10.0, 10.0, 2.4]     # m, rolling grid centred on the robot (x, y)
z_low: -0.1                   # m, bottom of the grid (the world's floor at z = 0); null: centred on the camera's height
min_opacity: 0.3              # splat points at least this opaque are surfaces
pixel_stride: 2               # training rays through every 2nd pixel row and column
max_cameras: 64               # the paper's N training poses published with the point cloud
far: 6.0                      # m, ray draw distance (null: to the grid's edge)
max_directions: 486           # direction bins per voxel, 6 n^2 (n = 9: worst-case gain error 0.067)
