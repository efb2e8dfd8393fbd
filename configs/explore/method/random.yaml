# A random reachable goal, replaced when reached (vista.plan.baselines.RandomPlanner). Every
# parameter and its default is a field of RandomPlannerConfig (goal_tolerance, min_goal_distance);
# the study shares the map, horizon and camera.
defaults:
  - /schema/random_planner@random
  - _self_
random:
  _target_: vista.explore.methods.random
  seed: ${seed}
  map: ${planning.map}
  horizon:
    waypoints: ${planning.waypoints}
    period: ${planning.period}
  view: ${planning.camera}
