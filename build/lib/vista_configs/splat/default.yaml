# Gaussian splat training (vista.splat). Keys are the fields of
#   train     -> vista.splat.trainer.TrainConfig (offline Trainer; Inria 3DGS defaults)
#   streaming -> vista.splat.streaming.StreamingConfig (online StreamingTrainer)
# Build with TrainConfig.from_dict(cfg.train) / StreamingConfig.from_dict(cfg.streaming).

train:
  lr_means: 1.6e-4          # x scene extent, exponential decay to lr_means_final
  lr_means_final: 1.6e-6    # x scene extent
  lr_means_steps: 30000
  lr_sh0: 2.5e-3
  lr_shN: 1.25e-4           # lr_sh0 / 20
  lr_opacity: 0.05          # on logits
  lr_scales: 5.0e-3         # on log-scales
  lr_quats: 1.0e-3
  lr_features: 2.5e-3
  ssim_weight: 0.2          # loss = 0.8 L1 + 0.2 (1 - SSIM) + depth_weight * depth L1
  depth_weight: 0.1
  random_background: false
  background: [0.0, 0.0, 0.0]
  sh_degree: 3
  sh_degree_interval: 1000  # one more SH band every 1000 steps
  scene_extent: null        # null: 1.1 x camera spread (median depth when cameras coincide)
  init: auto                # auto | depth | random
  init_stride: 4
  init_max_points: 100000
  init_random_count: 100000
  init_opacity: 0.1
  scene_box: null           # [[xmin, ymin, zmin], [xmax, ymax, zmax]] for init=random
  optimize: null            # null: every parameter group
  strategy:
    refine_start: 500
    refine_stop: 15000
    refine_every: 100
    reset_every: 3000
    grad_threshold: 2.0e-4
    percent_dense: 0.01
    split_samples: 2
    split_scale_divisor: 1.6
    prune_opacity: 0.005
    prune_screen_size: 20.0
    prune_world_size: 0.1
    prune_size_start: null  # null: after the first opacity reset (Inria)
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
  depth_margin: 0.1         # metres
  max_gaussians: null
  train_when_idle: true
  train:
    lr_means: 1.6e-4
    lr_means_final: 1.6e-4  # online: no decay
    lr_means_steps: 30000
    lr_sh0: 2.5e-3
    lr_shN: 1.25e-4
    lr_opacity: 0.05
    lr_scales: 5.0e-3
    lr_quats: 1.0e-3
    lr_features: 2.5e-3
    ssim_weight: 0.2
    depth_weight: 0.1
    random_background: false
    background: [0.0, 0.0, 0.0]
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
      refine_stop: null     # refine for as long as frames arrive
      refine_every: 100
      reset_every: 0        # never: a reset would blank the live map
      grad_threshold: 2.0e-4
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
