method:
  vista:
    name: vista
    seed: 1
    map:
      z_band:
      - 0.2
      - 1.2
      optimistic: false
      blind_spot: true
    frontiers:
      min_cluster_size: 3
    semantic:
      top_m: 64
      samples: 128
      min_value: 0.0
    gmm:
      components: 4
      bic_range: null
      min_std: 0.2
      max_points: 1024
      max_iter: 50
    trajectories:
      count: 64
      waypoints: 8
      period: 1.0
    headings:
      min_look_distance: 0.5
    score:
      c: 1.0
      beta: 0.95
      c_min: 0.5
      gamma: 0.9
      width: 32
      height: 24
      fov_deg: 70.0
      far: 6.0
      pixel_stride: 1
    detect:
      threshold: 0.5
      confirm_relevance: 0.6
      min_voxels: 4
      min_view_bins: 3
      view_sectors: 12
      confirm_observed: null
    _target_: vista.explore.methods.vista
  rtguide:
    seed: 1
    map:
      z_band:
      - 0.2
      - 1.2
      optimistic: false
      blind_spot: true
    horizon:
      waypoints: 8
      period: 1.0
    view:
      width: 32
      height: 24
      fov_deg: 70.0
      far: 6.0
    frontiers:
      min_cluster_size: 3
    gmm:
      components: 4
      bic_range: null
      min_std: 0.2
      max_points: 1024
      max_iter: 50
    count: 64
    k: 0.5
    lam: 1.0
    still: 0.0001
    max_gaussians: 20000
    min_look_distance: 0.5
    camera_chunk: 64
    _target_: vista.explore.methods.rtguide
  semantic:
    seed: 1
    map:
      z_band:
      - 0.2
      - 1.2
      optimistic: false
      blind_spot: true
    horizon:
      waypoints: 8
      period: 1.0
    view:
      width: 32
      height: 24
      fov_deg: 70.0
      far: 6.0
    _target_: vista.explore.methods.semantic
scene:
  name: easy
  layout:
    target: wagon
    difficulty: easy
    distance: far
    rooms:
    - 2
    - 1
    room_size:
    - 4.0
    - 4.0
    door_width: 1.2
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
    init_stride: 4
    init_max_points: 100000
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
    iterations_per_frame: 0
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
      sh_degree: 0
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
semantic:
  field:
    levels: 8
    features_per_level: 2
    log2_table_size: 15
    base_resolution: 16
    max_resolution: 128
    hidden_dim: 32
    hidden_layers: 1
    backend: warp
  trainer:
    rays_per_frame: 1024
    iterations: 2
    grid_lr: 0.03
    mlp_lr: 0.01
    mse_weight: 1.0
    cosine_weight: 1.0
    feature_cache: 256
    embed_chunk: 262144
  bounds_margin: 0.5
  relevance:
    mode: lerf
    temperature: 10.0
    negatives:
    - object
    - things
    - stuff
    - texture
map:
  voxel_size: 0.1
  extent:
  - 10.0
  - 10.0
  - 2.4
  z_low: -0.1
  min_opacity: 0.3
  pixel_stride: 2
  max_cameras: 64
  far: 6.0
  max_directions: 486
  observed_depth_tolerance: 0.05
encoder:
  name: label-text
  text: minilm
  patch_size: 4
  object_weight: 3.0
  noise: 0.0
  seed: 0
robot:
  step: 0.05
  tolerance: 0.1
  gain: 2.0
  yaw_gain: 2.0
  yaw_tolerance: 0.05
  name: sim
planning:
  margin: 0.1
  map:
    z_band:
    - 0.2
    - 1.2
    optimistic: false
    blind_spot: true
  waypoints: 8
  period: 1.0
  camera:
    width: 32
    height: 24
    fov_deg: 70.0
    far: 6.0
detect_band:
- 0.1
- 2.3
text_cache: vista/explore/minilm_texts.json
perception: oracle_map
sim:
  dt: 0.1
  budget: 30.0
  budget_factor: 8.0
  camera_rate: 2.0
  train_steps_per_second: 15.0
  replan_period: 1.0
init:
  turn: 6.283185307179586
  chunk: 0.5
camera:
  width: 64
  height: 48
  fov_deg: 70.0
detect:
  threshold: 0.65
  confirm_relevance: 0.8
  min_voxels: 4
  min_view_bins: 1
  view_sectors: 12
  confirm_observed: 0.8
success:
  radius: 1.0
trace:
  min_pixels: 4
seed: 1
scene_seed: 1
device: cpu
query:
  target: wagon
  text: find the wagon
resume:
  force: false
  ignore_code: true
log:
  rerun: false
  frames_every: 2
