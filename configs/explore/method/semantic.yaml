# Greedy semantic baseline (vista.plan.baselines.SemanticPlanner): to the most relevant point of
# the map, heading along the velocity (SemanticPlannerConfig); the study shares the map, horizon and camera.
defaults:
  - /schema/semantic_planner@semantic
  - _self_
semantic:
  _target_: vista.explore.methods.semantic
  seed: ${seed}
  map: ${planning.map}
  horizon:
    waypoints: ${planning.waypoints}
    period: ${planning.period}
  view: ${planning.camera}
