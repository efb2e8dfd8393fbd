# VISTA-Plan (paper Sec. IV-C, Algorithm 1): every parameter comes from configs/plan/vista.yaml;
# the study shares the map, horizon and camera with the other methods (`planning` in
# explore.yaml) and sizes the candidates for the CPU default (+preset=paper: 256).
# (The planner's own `detect` block is not read by the study: detection is the shared `detect`.)
defaults:
  - /plan@vista: vista
  - _self_
vista:
  _target_: vista.explore.methods.vista
  seed: ${seed}
  map: ${planning.map}
  trajectories:
    count: 64
    waypoints: ${planning.waypoints}
    period: ${planning.period}
  score:
    c_min: 0.5            # a floor under the decaying geometric weight (docs/explore.md, item 12)
    width: ${planning.camera.width}
    height: ${planning.camera.height}
    fov_deg: ${planning.camera.fov_deg}
    far: ${planning.camera.far}
