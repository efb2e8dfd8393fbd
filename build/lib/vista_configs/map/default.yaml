# VISTA-Map (vista.map.VoxelMap) and VISTA-Score (vista.score.vista_gain) parameters.
# The rolling grid of the exploration map, centred on the robot. The next-best-view study's
# VistaScorer has its own parameters in configs/method/vista.yaml (a grid over a static scene).
voxel_size: 0.1               # m, cube side
extent: [12.8, 12.8, 3.2]     # m, size of the rolling grid (128 x 128 x 32 voxels at 0.1 m)
max_directions: 486           # direction bins per voxel, 6 n^2 (n = 9: worst-case gain error 0.067)
min_opacity: 0.1              # splat points below this opacity are not surfaces
train_pixel_stride: 4         # training rays through every 4th pixel row and column
far: 6.0                      # m, draw distance of candidate rays (null: to the grid boundary)

candidate:                    # camera used to score candidate poses
  width: 64
  height: 48
  pixel_stride: 1

score:                        # G = sum_k gamma^(P-k) (c G_I(x_k) + G_S(x_k))
  c: 1.0                      # weight of the geometric gain
  gamma: 0.9                  # discount over waypoints
  beta: 0.95                  # decay of c over replanning steps: c_i = beta^i c_0
