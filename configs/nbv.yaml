# Next-best-view study (paper Sec. V-A): python -m experiments.nbv
# Protocol: initial views -> train `iterations` -> every method selects `views_per_round` views
# from the candidate pool -> train `iterations` more -> ... for `rounds` rounds; PSNR / SSIM /
# LPIPS on fixed test views every `eval_every` iterations. The defaults below are sized for a
# 2-core CPU (all five methods in a few minutes); `+preset=paper` is the paper-sized protocol.
# Each parameter has one home: the data sizes here, a dataset's identity in configs/dataset, a
# method's parameters in configs/method/<name>.yaml (on their dataclasses' defaults,
# vista.study.nbv.methods; presets change sizes), training in configs/splat.
defaults:
  - dataset: sim          # sim (generated in-process from `scene`) | blender | nerfstudio | your own
  - scene: default        # the simulated scene (configs/scene), read by dataset=sim only
  - method: [vista, fisherrf, bayesrays, random, uniform]   # the compared methods; 'method=[vista,toy]'
  - splat: default        # training hyper-parameters (configs/splat/default.yaml); the study's changes below
  - _self_

seed: 0                   # initial views, training noise, the methods' random streams
device: null              # null: vista.device.default() (cuda:0 when Warp sees a GPU)

resume:                   # a rerun in the same run directory keeps finished trials (docs/nbv.md)
  force: false            # true: rerun every trial
  ignore_code: false      # true: keep trials written by other code (same protocol and parameters)

data:
  max_pool: null          # keep at most this many pool views (evenly spaced); null: all
  max_test: 6             # fixed test views (evenly spaced over the test split)
  downscale: 16           # folder datasets: integer image downscale (lego 800 -> 50 px)
  width: 64               # sim: image size of the simulated captures
  height: 48
  fov_deg: 70.0           # sim: horizontal field of view
  pool_size: 40           # sim: candidate poses in the pool
  test_size: 6            # sim: held-out test poses (disjoint from the pool)
  scene_seed: 0           # sim: scene generation, candidate and test poses
  use_depth: true         # train on depth where pool frames carry it (sim; RGB-D folders' depth_file_path)

protocol:
  initial_views: 6
  initial: random         # random (seeded) | spread (farthest-point over the pool) | first
  iterations: 100         # T: training iterations before the first selection and after each
  rounds: 3               # R: selection rounds
  views_per_round: 2      # k
  eval_every: 50          # E: evaluate every E iterations (and at the end of every phase)
  share_initial: true     # methods of one process share the (identical) initial training phase
  grow: true              # selected RGB-D views add Gaussians where the splat's alpha < grow_alpha
  grow_alpha: 0.5
  grow_opacity: 0.5

splat:
  train:                  # vista.splat.trainer.TrainConfig fields, on top of configs/splat/default.yaml
    sh_degree: 1
    sh_degree_interval: 100
    init_stride: 4
    init_max_points: 3000
    init_random_count: 3000
    strategy:
      refine_start: 10000 # no densification in the short default runs

coverage:                 # the map of rounds[].coverage (test pixels still unobserved, the picks' cover):
  resolution: 32          #   a VISTA map of each method's splat and training views at selection time, one
  min_opacity: 0.3        #   yardstick for every method whichever job runs it (docs/nbv_fidelity.md); the
  scene_bounds: true      #   values of method.vista, and the presets size both

lpips:
  backbone: null          # local AlexNet state dict (torchvision keys features.*); null: no LPIPS
  heads: null             # local LPIPS v0.1 linear heads (lpips/weights/v0.1/alex.pth)

log:
  rerun: true             # write run.rrd (open with the Rerun viewer of rerun-sdk 0.41: `rerun run.rrd`)
  spawn: false            # also start a Rerun viewer and stream to it live
  connect: null           # also stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy
  splat: true             # write each method's final splat: splat_<method>.ply (Inria 3DGS) and .pt
  gain_images: 4          # candidates whose gain / uncertainty images go to run.rrd per round
  test_images: 2          # test renders logged per evaluation at the end of a phase

hydra:
  run:
    dir: outputs/nbv/${vista_tag:${dataset.kind},${scene.name},${oc.select:dataset.path,null},${data.scene_seed}}/${vista_methods:${method}}/seed${seed}
  sweep:
    dir: outputs/nbv/sweep
    subdir: ${vista_tag:${dataset.kind},${scene.name},${oc.select:dataset.path,null},${data.scene_seed}}/${vista_methods:${method}}/seed${seed}
  job:
    chdir: false
  callbacks:
    job_status:           # one line per finished sweep job, also appended to <sweep dir>/jobs.txt
      _target_: vista.study.callbacks.JobStatus
