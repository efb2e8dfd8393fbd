# The paper's RT-GuIDE baseline (vista.plan.baselines.RTGuidePlanner): high-change Gaussians seed
# the GMM, trajectories scored by high - lam * low uncertainty Gaussians in view.
rtguide:
  _target_: vista.explore.methods.rtguide
  seed: ${seed}
  map: ${planning.map}
  horizon:
    waypoints: ${planning.waypoints}
    period: ${planning.period}
  view: ${planning.camera}
  frontiers:
    min_cluster_size: 3
  gmm:                    # as VISTA-Plan's (configs/plan/vista.yaml)
    components: 4
    bic_range: null
    min_std: 0.2
    max_points: 1024
    max_iter: 50
  count: 64               # T targets drawn from the GMM (as VISTA's count)
  k: 0.5                  # high / low = mean +- k std of the changes (RT-GuIDE)
  lam: 1.0                # weight of the low-uncertainty count (RT-GuIDE)
  still: 1.0e-4           # m, changes below this count as unchanged
  max_gaussians: 20000
  min_look_distance: 0.5
  camera_chunk: 64
