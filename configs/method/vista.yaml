# VISTA's view-diversity gain G_I (paper Sec. IV-C): vista.score.VistaScorer through
# vista.study.nbv.methods.vista. Every parameter and its default is a field of
# vista.study.nbv.methods.VistaMethod (resolution, min_opacity, tie_break and batch_aware are
# VistaScorer's own defaults; scene_bounds, greedy); this file changes the grid size to the CPU
# default's (library: the authors' 100^3; +preset=paper: 128, +preset=tiny: 16).
defaults:
  - /schema/nbv_vista@vista
  - _self_
vista:
  _target_: vista.study.nbv.methods.vista
  resolution: 32          # size: the longest side of the grid box gets this many voxels
