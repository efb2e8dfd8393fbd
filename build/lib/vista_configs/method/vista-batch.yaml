# VISTA with the batch-aware gain (beyond the paper, docs/nbv_fidelity.md): within a round each
# pick counts as seen, in the voxels its rays stop in (unobserved ones included), before the
# next candidate is scored, so one round's picks spread. The same target as vista.yaml with
# batch_aware: true, and every other value follows method.vista's (the values after the comma
# are vista.yaml's, for runs without it), so 'method=[vista,vista-batch,...]' compares the two
# batch rules on one grid, from one shared initial phase. At k = 1 it is the paper's selection.
vista-batch:
  _target_: vista.study.nbv.methods.vista
  resolution: ${oc.select:method.vista.resolution,32}
  min_opacity: ${oc.select:method.vista.min_opacity,0.3}
  tie_break: ${oc.select:method.vista.tie_break,random}
  scene_bounds: ${oc.select:method.vista.scene_bounds,true}
  greedy: false           # the other batch rule (each pick integrated as a training camera): exclusive
  batch_aware: true
