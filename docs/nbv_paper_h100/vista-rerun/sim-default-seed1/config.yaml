dataset:
  kind: sim
scene:
  name: default
  layout:
    target: wagon
    difficulty: any
    distance: any
method:
  vista:
    resolution: 128
    min_opacity: 0.3
    tie_break: random
    scene_bounds: true
    greedy: false
    batch_aware: false
    _target_: vista.study.nbv.methods.vista
  vista-batch:
    _target_: vista.study.nbv.methods.vista
    resolution: 128
    min_opacity: 0.3
    tie_break: random
    scene_bounds: true
    greedy: false
    batch_aware: true
  bayesrays:
    lod: 7
splat:
  train:
    lr_means: 0.00016
    lr_means_final: 1.6e-06
    lr_means_steps: 30000
    lr_sh0: 0.0025
    lr_shN: 0.000125
    lr_opacity: 0.05
    lr_scales: 0.005
    lr_quats: 0.001
    lr_features: 0.0025
    ssim_weight: 0.2
    depth_weight: 0.1
    random_background: false
    background:
    - 0.0
    - 0.0
    - 0.0
    sh_degree: 3
    sh_degree_interval: 1000
    scene_extent: null
    init: auto
    init_stride: 2
    init_max_points: 200000
    init_random_count: 100000
    init_opacity: 0.1
    scene_box: null
    optimize: null
    strategy:
      refine_start: 500
      refine_stop: 15000
      refine_every: 100
      reset_every: 3000
      grad_threshold: 0.0002
      percent_dense: 0.01
      split_samples: 2
      split_scale_divisor: 1.6
      prune_opacity: 0.005
      prune_screen_size: 20.0
      prune_world_size: 0.1
      prune_size_start: null
      reset_opacity: 0.01
      near: 0.01
      max_gaussians: null
  streaming:
    iterations_per_frame: 20
    recent_window: 4
    recent_fraction: 0.5
    min_frames: 1
    add_stride: 2
    add_scale: 1.0
    add_opacity: 0.5
    alpha_threshold: 0.5
    depth_margin: 0.1
    max_gaussians: null
    train_when_idle: true
    train:
      lr_means: 0.00016
      lr_means_final: 0.00016
      lr_means_steps: 30000
      lr_sh0: 0.0025
      lr_shN: 0.000125
      lr_opacity: 0.05
      lr_scales: 0.005
      lr_quats: 0.001
      lr_features: 0.0025
      ssim_weight: 0.2
      depth_weight: 0.1
      random_background: false
      background:
      - 0.0
      - 0.0
      - 0.0
      sh_degree: 3
      sh_degree_interval: 500
      scene_extent: null
      init: depth
      init_stride: 4
      init_max_points: 100000
      init_random_count: 100000
      init_opacity: 0.1
      scene_box: null
      optimize: null
      strategy:
        refine_start: 100
        refine_stop: null
        refine_every: 100
        reset_every: 0
        grad_threshold: 0.0002
        percent_dense: 0.01
        split_samples: 2
        split_scale_divisor: 1.6
        prune_opacity: 0.005
        prune_screen_size: 20.0
        prune_world_size: 0.1
        prune_size_start: 500
        reset_opacity: 0.01
        near: 0.01
        max_gaussians: null
seed: 1
device: cuda:0
resume:
  force: false
  ignore_code: false
data:
  max_pool: null
  max_test: 25
  downscale: 2
  width: 320
  height: 240
  fov_deg: 70.0
  pool_size: 100
  test_size: 20
  scene_seed: 0
  use_depth: true
protocol:
  initial_views: 4
  initial: random
  iterations: 1000
  rounds: 4
  views_per_round: 4
  eval_every: 250
  share_initial: true
  grow: true
  grow_alpha: 0.5
  grow_opacity: 0.5
coverage:
  resolution: 128
  min_opacity: 0.3
  scene_bounds: true
lpips:
  backbone: null
  heads: null
log:
  rerun: false
  spawn: false
  connect: null
  splat: true
  gain_images: 8
  test_images: 4
