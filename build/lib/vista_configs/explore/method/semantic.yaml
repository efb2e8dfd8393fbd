# Greedy semantic baseline (vista.plan.baselines.SemanticPlanner): to the most relevant point of
# the map, heading along the velocity.
semantic:
  _target_: vista.explore.methods.semantic
  seed: ${seed}
  map: ${planning.map}
  horizon:
    waypoints: ${planning.waypoints}
    period: ${planning.period}
  view: ${planning.camera}
