# VISTA-Plan (paper Sec. IV-C, Algorithm 1): vista.plan.VistaPlanner. Every parameter of the
# planner and of target detection; vista.plan.config.VistaPlannerConfig mirrors this file.
# Robot limits, radius and camera mount come from the episode's RobotModel (PlannerInput.robot).
name: vista
seed: 0                       # with the replan index, seeds every draw: same input -> same plan

map:                          # flatten + search mask
  z_band: [0.2, 1.2]          # m, the robot's height band; floor and ceiling left out
  optimistic: false           # true: paths may cross unobserved cells
  blind_spot: true            # unobserved voxels in the cones under and over the camera count as free

frontiers:
  min_cluster_size: 3         # cells; smaller frontier clusters are dropped (and counted)

semantic:                     # categorical samples over the top-m cells by summed relevance
  top_m: 64
  samples: 128                # n; their number against the frontier cells weighs semantics in the GMM
  min_value: 0.0              # a cell competes only with a summed relevance above this

gmm:                          # scikit-learn GaussianMixture over frontier cells + semantic samples
  components: 4
  bic_range: null             # e.g. [1, 6]: choose the size by BIC instead of `components`
  min_std: 0.2                # m, added to every covariance's diagonal as variance
  max_points: 1024            # fit to a seeded subset when there are more points
  max_iter: 50

trajectories:
  count: 256                  # T targets drawn from the GMM (duplicate paths collapse)
  waypoints: 8                # P waypoints per trajectory
  period: 1.0                 # s between waypoints: spacing = max_speed x period, yaw step = max_yaw_rate x period

headings:
  min_look_distance: 0.5      # m; look-at points (frontier centroids, GMM means) nearer than this are ignored

score:                        # G = sum_k gamma^(P-k) (c_i G_I(x_k) + G_S(x_k)), c_i = c beta^i
  c: 1.0                      # c_0, weight of the geometric gain at the first replan
  beta: 0.95                  # decay per replan index
  gamma: 0.9                  # discount over waypoints
  width: 64                   # scoring camera, pixels
  height: 48
  fov_deg: 70.0               # horizontal field of view
  far: 6.0                    # m, draw distance of scoring rays (null: to the grid's edge)
  pixel_stride: 1

detect:                       # vista.plan.detect_targets / confirmed (the stopping rule)
  threshold: 0.5              # voxels with relevance above this form detections
  confirm_relevance: 0.6      # a confirmed detection's mean relevance
  min_voxels: 4
  min_view_bins: 3            # distinct view sectors it was seen from
  view_sectors: 12            # azimuth sectors of 30 degrees
  confirm_observed: null      # the relevance the camera observed in its voxels (null: no such test)
