# Next-best-view study (paper Sec. V-A): python -m experiments.nbv
# Protocol: initial views -> train `iterations` -> every method selects `views_per_round` views
# from the candidate pool -> train `iterations` more -> ... for `rounds` rounds; PSNR / SSIM /
# LPIPS on fixed test views every `eval_every` iterations. The defaults below are sized for a
# 2-core CPU (all five methods in < 10 minutes); `+preset=paper` is the paper-sized protocol.
defaults:
  - dataset: sim        # sim: generated in-process from the `scene` group; blender / nerfstudio: a folder
  - scene: default       # simulated scene (configs/scene), used by dataset=sim
  - method: all
  - splat: default        # training hyper-parameters (configs/splat/default.yaml); overridden below
  - override hydra/launcher: joblib   # parallel local sweeps (-m)
  - _self_

seed: 0
device: null            # null: vista.device.default() (cuda:0 when Warp sees a GPU)
path: null              # dataset folder for dataset=blender / nerfstudio (null: the dataset config's)
dataset_kind: null      # null: the dataset group's choice; sim | blender | nerfstudio for custom configs
force: false            # rerun trials whose results.json is already complete

data:
  downscale: 16         # blender / nerfstudio: image downscale (lego 800 -> 50 px); null: the dataset's
  scene_seed: 0         # sim: scene generation, candidate and test poses
  max_pool: null        # keep at most this many pool views (evenly spaced); null: all
  max_test: 6           # fixed test views (evenly spaced over the test split)
  width: 64             # sim: image size of the simulated captures
  height: 48
  fov_deg: 70.0
  pool_size: 40         # sim: candidate poses in the pool
  test_size: 6          # sim: held-out test poses (disjoint from the pool)
  use_depth: true       # train on depth where frames carry it (sim; RGB-D folders' depth_file_path)

protocol:
  initial_views: 6
  initial: random       # random (seeded) | spread (farthest-point over the pool) | first
  iterations: 100       # T: training iterations before the first selection and after each
  rounds: 3             # R: selection rounds
  views_per_round: 2    # k
  eval_every: 50        # E: evaluate every E iterations (and at the end of every phase)
  share_initial: true   # methods of one process share the (identical) initial training phase
  grow: true            # selected RGB-D views add Gaussians where the splat's alpha < grow_alpha
  grow_alpha: 0.5
  grow_opacity: 0.5

splat:
  train:                # vista.splat.trainer.TrainConfig fields, on top of configs/splat/default.yaml
    sh_degree: 1
    sh_degree_interval: 100
    init_stride: 4
    init_max_points: 3000
    init_random_count: 3000
    strategy:
      refine_start: 10000 # no densification in the short default runs

scorers:                # parameters of every method (the `method` group picks which run)
  vista:
    resolution: 32
    scene_bounds: true  # sim: the VoxelMap spans the scene's box (else the splat's bounding box)
    min_opacity: 0.3    # the map's point cloud: Gaussians at least this opaque (see experiments/nbv.py)
    greedy: false       # true: greedy batches (each pick integrated as a training camera, rescore)
    batch_aware: false  # true: each pick counts as seen where its rays stop, unobserved voxels included, before the next is scored (docs/nbv_fidelity.md)
    tie_break: random   # equal gains: seeded random order (index: lowest pool index; see experiments/nbv.py)
  fisherrf:
    params: [means, sh_dc, sh_rest, log_scales, opacity_logits]
    damping: 1.0e-6
  bayesrays:
    lod: 5
  random: {}
  uniform:
    angle_weight: 1.0

lpips:
  backbone: null        # local AlexNet state dict (torchvision keys features.*); null: no LPIPS
  heads: null           # local LPIPS v0.1 linear heads (lpips/weights/v0.1/alex.pth)

log:
  rerun: true           # write run.rrd
  gain_images: 4        # candidates whose gain / uncertainty images go to run.rrd per round
  test_images: 2        # test renders logged per evaluation at the end of a phase

hydra:
  run:
    dir: outputs/nbv/${vista_tag:${hydra:runtime.choices.dataset},${scene.name},${path},${dataset.path},${data.scene_seed}}/${method.name}/seed${seed}
  sweep:
    dir: outputs/nbv/sweep
    subdir: ${vista_tag:${hydra:runtime.choices.dataset},${scene.name},${path},${dataset.path},${data.scene_seed}}/${method.name}/seed${seed}
  job:
    chdir: false
