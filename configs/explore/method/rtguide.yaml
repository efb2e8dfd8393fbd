# The paper's RT-GuIDE baseline (vista.plan.baselines.RTGuidePlanner): high-change Gaussians seed
# the GMM, trajectories scored by high - lam * low uncertainty Gaussians in view. Every parameter
# and its default is a field of RTGuideConfig (frontiers, gmm as VISTA-Plan's, k, lam, still,
# max_gaussians, min_look_distance, camera_chunk); the study shares the map, horizon and camera and
# sizes the draws for the CPU default (+preset=paper: 256).
defaults:
  - /schema/rtguide@rtguide
  - _self_
rtguide:
  _target_: vista.explore.methods.rtguide
  seed: ${seed}
  map: ${planning.map}
  horizon:
    waypoints: ${planning.waypoints}
    period: ${planning.period}
  view: ${planning.camera}
  count: 64               # T targets drawn from the GMM (as VISTA's count)
