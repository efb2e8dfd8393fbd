# FisherRF (Jiang et al., ECCV 2024): expected information gain from the splat's Fisher diagonal,
# greedy over the batch. vista.score.FisherRFScorer through vista.study.nbv.methods.fisherrf.
fisherrf:
  _target_: vista.study.nbv.methods.fisherrf
  params: [means, sh_dc, sh_rest, log_scales, opacity_logits]
  damping: 1.0e-6
