# Nearest frontier (Yamauchi 1997; vista.plan.baselines.FrontierPlanner), heading along the velocity.
# Every parameter and its default is a field of FrontierPlannerConfig (frontiers.min_cluster_size,
# min_goal_distance, visited_radius); the study shares the map, horizon and camera.
defaults:
  - /schema/frontier@frontier
  - _self_
frontier:
  _target_: vista.explore.methods.frontier
  seed: ${seed}
  map: ${planning.map}
  horizon:
    waypoints: ${planning.waypoints}
    period: ${planning.period}
  view: ${planning.camera}
