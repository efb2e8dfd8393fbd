# FisherRF (Jiang et al., ECCV 2024): expected information gain from the splat's Fisher diagonal,
# greedy over the batch. vista.score.FisherRFScorer through vista.study.nbv.methods.fisherrf; every
# parameter and its default is a field of vista.study.nbv.methods.FisherRFMethod (params, damping:
# FisherRFScorer's own defaults).
defaults:
  - /schema/nbv_fisherrf@fisherrf
  - _self_
fisherrf:
  _target_: vista.study.nbv.methods.fisherrf
