# Closed-loop open-vocabulary object search (paper Sec. V-B, Table I, in simulation):
#   python -m experiments.explore                       # every method, one seed, small scene (2-core CPU)
#   python -m experiments.explore scene=hard query.text="something to climb up"
#   python -m experiments.explore -m seed=0,1,2 scene=easy,hard scene.layout.target=ladder,sofa,wagon
#   python -m experiments.explore +preset=paper         # paper-sized, one GPU (experiments/explore_sweep.sh)
#   python -m experiments.explore report outputs/explore/sweep
# This folder is the study's config root (its groups `method` and `preset` are its own); the
# shared groups (scene, splat, semantic, encoder, plan) come from the configs/ folder above it.
# Decisions and the protocol: docs/explore.md.
defaults:
  - method: [vista, rtguide, semantic, frontier, random]   # configs/explore/method; 'method=[vista,semantic]'
  - scene: hard           # configs/scene: hard (target hidden from the start) | easy (visible)
  - splat: default        # configs/splat: its `streaming` part trains the splat online
  - semantic: default     # configs/semantic: the field and the relevance of the query
  - map: default          # configs/map: the VoxelMap rebuilt at every replan (vista.online.MapConfig)
  - encoder: label-text-fine   # label-text (MiniLM, offline) with 4 px patches | label-text | clip (local weights)
  - robot: sim            # configs/robot: sim (simulated time) | mavlink (PX4 offboard, fake vehicle) | spot
  - /schema/episode@_here_  # EpisodeConfig's own values: perception, text_cache, detect_band, planning.margin
  - /schema/sim@sim       # the episode's groups start from their dataclasses' defaults (vista.explore.config,
  - /schema/init@init     # vista.plan.config.DetectConfig, MapConfig); below: what this study changes
  - /schema/camera@camera
  - /schema/detect@detect
  - /schema/success@success
  - /schema/trace@trace
  - /schema/plan_map@planning.map
  - _self_

seed: 0                   # training noise, the field, the planners' draws
scene_seed: ${seed}       # scene generation: every seed is a new scene by default
device: null              # null: vista.device.default() (cuda:0 when Warp sees a GPU)
# From schema/episode (vista.explore.EpisodeConfig's defaults and docstring; vista.study.configs.EPISODE_KEYS):
#   perception         the perception ladder, every method alike: learned | oracle_semantics (the learned
#                      splat, the simulator's labels as relevance) | oracle_map (the simulator's depth and
#                      labels of the captured frames, no splat); docs/explore.md
#   text_cache         path of cached text embeddings (vista/explore/minilm_texts.json): no text model needed
#   detect_band        m: voxels with centres in this height range form detections (not the floor's layers)
#   planning.margin    m added to the robot radius when planners inflate obstacles (docs/explore.md)

scene:                    # on top of configs/scene/<name>.yaml (vista.sim.SceneLayout fields)
  layout:
    rooms: [2, 1]         # the CPU default's small scene (the paper preset: 2 x 2 rooms)
    room_size: [4.0, 4.0]
    door_width: 1.2       # m (frame included): a 0.5 m robot with its 0.1 m planning margin fits a 0.1 m grid
    target: ladder        # the class placed in the scene (ladder, sofa, wagon, person, chair, ...)
    distance: medium      # close (< 2.5 m path) | medium | far (>= 5 m) | any

query:
  target: ${scene.layout.target}   # the class whose instances count as success (the planner never sees it)
  text: find the ${query.target}   # what the planner is told; paraphrases work by embedding similarity

sim:                      # simulated time (vista.explore.config.SimConfig: dt 0.1 s, camera_rate 2 Hz, replan_period 1 s)
  budget: 30.0            # s, the battery limit where budget_factor is null (or no goal is reachable)
  budget_factor: 8.0      # budget = initialisation turn + 8 x (shortest path / speed limit), every method alike:
                          # the paper's slowest successes travelled ~7 x the shortest path (docs/explore.md)
  train_steps_per_second: 15.0  # splat + field steps per simulated second

# init (InitConfig: the paper's initialisation, a full turn at the yaw-rate limit, 0.5 s per set point),
# camera (CameraConfig: the robot's 64 x 48 RGB-D camera, 70 degrees), success (SuccessConfig: radius 1 m)
# and trace (TraceConfig: min_pixels 4) keep their dataclasses' defaults.

detect:                   # the stopping rule every method shares (vista.plan.DetectConfig; detect_targets / confirmed)
  threshold: 0.65         # relevance a voxel must exceed to join a detection
  confirm_relevance: 0.8  # mean relevance of a confirmed detection (docs/explore.md: why 0.8)
  min_view_bins: 1        # seen from 1 of 12 azimuth sectors, the observed test below guarding it (docs/explore.md items 4 and 10: why not 2 or 3)
  confirm_observed: 0.8   # and the camera itself saw the query there (vista.online.observations; docs/explore.md: why)

planning:                 # what every method shares: the map it plans on, its horizon and camera
  # margin: schema/episode's (above); map: vista.plan.config.MapConfig's defaults (z_band [0.2, 1.2] m,
  # optimistic false, blind_spot true), through /schema/plan_map
  waypoints: 8
  period: ${sim.replan_period}   # s between waypoints
  camera:                 # scoring / visibility camera of the planners
    width: 32
    height: 24
    fov_deg: ${camera.fov_deg}
    far: ${map.far}

splat:
  streaming:
    iterations_per_frame: 0   # training follows sim.train_steps_per_second
    train:
      sh_degree: 0            # low-resolution CPU images: colour only
semantic:
  field:                  # a small hash grid for the CPU default (configs/semantic: the full one)
    levels: 8
    log2_table_size: 15
    max_resolution: 128
    hidden_dim: 32
    hidden_layers: 1
  trainer:
    rays_per_frame: 1024
    iterations: 2         # field steps per splat step: the field is the slower learner (docs/explore.md)
    grid_lr: 3.0e-2
    mlp_lr: 1.0e-2
resume:                   # a rerun in the same run directory keeps finished episodes
  force: false
  ignore_code: false

log:
  rerun: true             # run.rrd per episode
  frames_every: 2         # camera images of every 2nd frame go to run.rrd

hydra:
  run:
    dir: outputs/explore/${scene.name}_${scene_seed}_${scene.layout.target}_${scene.layout.distance}/${vista_slug:${query.text}}/seed${seed}${vista_perception_suffix:${perception}}
  sweep:
    dir: outputs/explore/sweep
    subdir: ${scene.name}_${scene_seed}_${scene.layout.target}_${scene.layout.distance}/${vista_slug:${query.text}}/seed${seed}${vista_perception_suffix:${perception}}
  job:
    chdir: false
  callbacks:
    job_status:           # one line per finished sweep job, also appended to <sweep dir>/jobs.txt
      _target_: vista.study.callbacks.JobStatus
  job_logging:            # per-step INFO lines (the rolling grid's skipped points, every trajectory sent)
    loggers:              # would bury the per-episode lines: warnings and above only
      vista.map.voxel_map:
        level: WARNING
      vista.robot.interface:
        level: WARNING
  searchpath:
    - file://${vista_configs:}
