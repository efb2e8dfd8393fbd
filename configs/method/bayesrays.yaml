# Bayes' Rays (Goli et al., CVPR 2024): spatial uncertainty from a Laplace approximation over a
# deformation grid of 2^lod cells per axis. vista.score.BayesRaysScorer through
# vista.study.nbv.methods.bayesrays (its parameter: vista.study.nbv.methods.BayesRaysMethod).
# lod is a size: the CPU default's (library 8; +preset=paper: 7).
defaults:
  - /schema/nbv_bayesrays@bayesrays
  - _self_
bayesrays:
  _target_: vista.study.nbv.methods.bayesrays
  lod: 5
