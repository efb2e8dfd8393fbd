# Bayes' Rays (Goli et al., CVPR 2024): spatial uncertainty from a Laplace approximation over a
# deformation grid of 2^lod cells per axis. vista.score.BayesRaysScorer through
# vista.study.nbv.methods.bayesrays. lod is a size: the CPU default's (library 8; +preset=paper: 7).
bayesrays:
  _target_: vista.study.nbv.methods.bayesrays
  lod: 5
