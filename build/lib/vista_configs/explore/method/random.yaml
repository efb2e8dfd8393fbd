# A random reachable goal, replaced when reached (vista.plan.baselines.RandomPlanner).
random:
  _target_: vista.explore.methods.random
  seed: ${seed}
  map: ${planning.map}
  horizon:
    waypoints: ${planning.waypoints}
    period: ${planning.period}
  view: ${planning.camera}
  goal_tolerance: 0.3     # m
  min_goal_distance: 1.0  # m of path
