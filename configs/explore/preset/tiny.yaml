# @package _global_
# A seconds-long episode per method for tests and smoke runs: python -m experiments.explore +preset=tiny
sim:
  budget: 5.0
  budget_factor: null      # the fixed 5 s budget
  train_steps_per_second: 4.0
init:
  turn: 2.0               # rad: a part of the circle is enough to test the phase
camera:
  width: 32
  height: 24
map:
  voxel_size: 0.2
  extent: [8.0, 8.0, 2.4]
  max_cameras: 16
planning:
  waypoints: 4
  camera:
    width: 16
    height: 12
method:
  vista:
    trajectories:
      count: 16
  rtguide:
    count: 16
semantic:
  field:
    levels: 4
    log2_table_size: 12
    max_resolution: 32
    hidden_dim: 16
  trainer:
    rays_per_frame: 256
log:
  frames_every: 4
