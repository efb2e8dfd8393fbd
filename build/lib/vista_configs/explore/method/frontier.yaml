# Nearest frontier (Yamauchi 1997; vista.plan.baselines.FrontierPlanner), heading along the velocity.
frontier:
  _target_: vista.explore.methods.frontier
  seed: ${seed}
  map: ${planning.map}
  horizon:
    waypoints: ${planning.waypoints}
    period: ${planning.period}
  view: ${planning.camera}
  frontiers:
    min_cluster_size: 3
  min_goal_distance: 0.5  # m of path: nearer frontiers are skipped
  visited_radius: 0.3     # m: frontiers whose goal the robot already visited are skipped
