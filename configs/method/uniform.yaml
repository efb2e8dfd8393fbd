# Uniform coverage: greedy farthest-point sampling of camera positions and directions
# (NeRF Director found it hard to beat). vista.score.UniformScorer; its parameter and default:
# vista.study.nbv.methods.UniformMethod (angle_weight, UniformScorer's own default).
defaults:
  - /schema/nbv_uniform@uniform
  - _self_
uniform:
  _target_: vista.study.nbv.methods.uniform
