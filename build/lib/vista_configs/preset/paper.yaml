# @package _global_
# Paper-sized protocol (Sec. V-A: 1000 iterations before and after each selection; FisherRF's
# schedule adds views up to 20): for a CUDA GPU. python -m experiments.nbv +preset=paper
data:
  downscale: 2
  max_test: 25
  width: 320
  height: 240
  pool_size: 100
  test_size: 20
protocol:
  initial_views: 4
  iterations: 1000
  rounds: 4
  views_per_round: 4
  eval_every: 250
splat:
  train:
    sh_degree: 3
    sh_degree_interval: 1000
    init_stride: 2
    init_max_points: 200000
    init_random_count: 100000
    strategy:
      refine_start: 500
coverage:
  resolution: 128
method:
  vista:
    resolution: 128
  bayesrays:
    lod: 7
log:
  gain_images: 8
  test_images: 4
