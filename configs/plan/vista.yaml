# VISTA-Plan (paper Sec. IV-C, Algorithm 1): vista.plan.VistaPlanner. Every parameter of the
# planner and of target detection, and its default, is a field of vista.plan.config.VistaPlannerConfig:
#   name, seed                 with the replan index, seeds every draw: same input -> same plan
#   map                        flatten + search mask (z_band, optimistic, blind_spot)
#   frontiers                  min_cluster_size
#   semantic                   top_m, samples, min_value (categorical samples by summed relevance)
#   gmm                        components, bic_range, min_std, max_points, max_iter
#   trajectories               count, waypoints, period
#   headings                   min_look_distance
#   score                      c, beta, c_min, gamma (G = sum_k gamma^(P-k) (c_i G_I + G_S),
#                              c_i = max(c beta^i, c_min): c_min 0 is the paper's schedule),
#                              width, height, fov_deg, far, pixel_stride (the scoring camera)
#   detect                     threshold, confirm_relevance, min_voxels, min_view_bins, view_sectors,
#                              confirm_observed
# This file starts from them; a study or preset changes what it needs (method.vista.gmm.components=3).
# Robot limits, radius and camera mount come from the episode's RobotModel (PlannerInput.robot).
defaults:
  - /schema/plan@_here_
  - _self_
