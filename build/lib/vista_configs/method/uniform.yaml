# Uniform coverage: greedy farthest-point sampling of camera positions and directions
# (NeRF Director found it hard to beat). vista.score.UniformScorer.
uniform:
  _target_: vista.study.nbv.methods.uniform
  angle_weight: 1.0
