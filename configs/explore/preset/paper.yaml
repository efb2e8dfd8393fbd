# @package _global_
# Paper-sized object search (Sec. V-B, Table I) for one CUDA GPU: python -m experiments.explore +preset=paper
# The paper's maps are 2 x 2 rooms here (8 x 8 m); explore.yaml's budget rule (60 s where no goal is
# reachable); a 128 x 96 RGB-D camera at 4 Hz; 20 splat + field steps per simulated second (RT-GuIDE
# maps at 10 iterations per second); the full semantic field (configs/semantic); VISTA's 256
# candidates scored at 64 x 48 rays. 120 episodes (12 per method per map) were sized for about 10
# minutes of one H100 with 12 jobs side by side at a fixed 60 s budget; the budget rule makes far
# targets' episodes longer (docs/explore.md, GPU runbook).
# experiments/explore_sweep.sh runs it for both maps, three targets and several seeds side by side.
scene:
  layout:
    rooms: [2, 2]
sim:
  budget: 60.0
  camera_rate: 4.0
  train_steps_per_second: 20.0
camera:
  width: 128
  height: 96
map:
  extent: [12.8, 12.8, 2.4]   # 128 x 128 x 24 voxels: the whole 8 x 8 m floor from any start
  max_cameras: 100
planning:
  camera:
    width: 64
    height: 48
method:
  vista:
    trajectories:
      count: 256
  rtguide:
    count: 256
semantic:                 # back to configs/semantic's field (the CPU default shrinks it)
  field:
    levels: 16
    log2_table_size: 19
    max_resolution: 1024
    hidden_dim: 64
    hidden_layers: 2
  trainer:
    rays_per_frame: 4096
    iterations: 1
    grid_lr: 1.0e-2
    mlp_lr: 3.0e-3
splat:
  streaming:
    train:
      sh_degree: 3
log:
  rerun: false            # a 60 s episode at 4 Hz is a large recording: turn on per run (log.rerun=true)
