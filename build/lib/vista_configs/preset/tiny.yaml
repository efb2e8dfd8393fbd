# @package _global_
# A seconds-long configuration for tests and smoke runs.
data:
  downscale: 32
  max_pool: 8
  max_test: 2
  width: 32
  height: 32
  pool_size: 8
  test_size: 2
protocol:
  initial_views: 2
  iterations: 4
  rounds: 1
  views_per_round: 2
  eval_every: 4
splat:
  train:
    sh_degree: 0
    init_stride: 8
    init_max_points: 300
    init_random_count: 300
coverage:
  resolution: 16
method:
  vista:
    resolution: 16
  bayesrays:
    lod: 3
log:
  gain_images: 2
  test_images: 1
