# @package _global_
# The paper's horizon (Fig. 4: "about 50K iterations"): 4 initial views, then 19 selections of
# k = 1 view, one every 2500 iterations: 20 phases x 2500 = 50,000 iterations, 23 views at the
# end. Images, pools and the splat recipe are the paper-sized protocol's (preset/paper.yaml).
# Why k = 1 and 2500, what it costs and how to run it: docs/nbv_fidelity.md.
#   python -m experiments.nbv +preset=long                 # one job (CUDA GPU)
#   PRESET=long DATA=../shared/data bash experiments/paper_sweep.sh outputs/nbv/long
defaults:
  - paper
  - _self_

protocol:
  iterations: 2500      # a selection every 2500 iterations (the issue's 1000-2500: the longest)
  rounds: 19
  views_per_round: 1    # k = 1 (k = 2 would need 42 views: all but one of fox's 43 pool frames)
  eval_every: 2500      # once per phase, at its end
splat:
  train:
    strategy:
      max_gaussians: 600000  # bounds memory and time per job side by side (densification runs to 15k)
