# VISTA's view-diversity gain G_I (paper Sec. IV-C): vista.score.VistaScorer through
# vista.study.nbv.methods.vista. Every value but the grid size is the library's default
# (tests/test_study_methods.py checks it); the size is the CPU default's (library: the authors'
# 100^3; +preset=paper: 128, +preset=tiny: 16).
vista:
  _target_: vista.study.nbv.methods.vista
  resolution: 32          # size: the longest side of the grid box gets this many voxels
  min_opacity: 0.3        # the map's point cloud: Gaussians at least this opaque (docs/nbv.md)
  tie_break: random       # equal gains: seeded random order | index (lowest pool index)
  scene_bounds: true      # sim: the grid spans the scene's box (else the splat's bounding box, padded)
  greedy: false           # true: each pick integrated as a training camera before rescoring
  batch_aware: false      # true: each pick counts as seen where its rays stop before the next is scored (vista-batch)
