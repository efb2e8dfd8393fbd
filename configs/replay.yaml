# Replay a ROS 2 bag (MCAP) through the online mapper (splat + semantic field + VoxelMap), logged to Rerun.
#   python -m experiments.replay bag=run.mcap
#   python -m experiments.replay bag=run.mcap query="a place to sit" rate=1.0
#   python -m experiments.replay bag=run.mcap query="a place to sit" planner.enabled=true
#   python -m experiments.replay bag=real.mcap topics.pose=null topics.world_frame=map encoder=clip encoder.path=/weights/clip
# Topic defaults: a RealSense-style RGB-D camera plus odometry, as the project's writer records them
# (python -m experiments.capture writes capture.mcap with these topics and ground-truth labels).
defaults:
  - splat: default
  - map: default
  - semantic: default
  - encoder: label-text
  - plan@planner: vista     # VISTA-Plan's parameters (configs/plan/vista.yaml), used with planner.enabled=true
  - _self_

bag: null             # path of the .mcap bag (required)
out: null             # output folder; null = the Hydra run directory
device: null          # "cpu", "cuda:0"; null = vista.device.default()
seed: 0
rate: null            # null: as fast as possible (deterministic); r: play at r x the bag's rate
downscale: 1          # integer image downscale after undistortion
query: null           # open-vocabulary query whose relevance is set on the VoxelMap (needs the semantic field)
rerun: true           # write run.rrd
topics:               # vista.robot.bag.BagTopics
  image: /camera/color/image_raw                    # sensor_msgs/Image or CompressedImage
  depth: /camera/aligned_depth_to_color/image_raw   # 16UC1 mm / 32FC1 m, registered to the colour image
  camera_info: /camera/color/camera_info
  pose: /odom                                       # nav_msgs/Odometry or geometry_msgs/PoseStamped; null: TF only
  tf: /tf
  tf_static: /tf_static
  labels: /camera/labels/image_raw                  # simulator bags only; absent: no labels
  world_frame: null                                 # null: the pose topic's frame (or the TF root)
  pose_frame: base_link                             # the frame a PoseStamped describes
  camera_frame: null                                # null: the image header's frame_id
  camera_axes: opencv                               # opencv (ROS optical frame) | flu
  tolerance: 0.02                                   # s, stamp matching
  max_pending: 64
map:                  # configs/map (vista.online.MapConfig, the episode's map) plus:
  update_every: 10    # frames between VoxelMap rebuilds (and at the end)
  max_cameras: 20     # training cameras integrated into the VoxelMap
semantic:
  enabled: true       # off automatically (with the reason) when the encoder cannot run on the bag
planner:
  enabled: false      # true: VISTA-Plan's plan for `query` from the last camera on the final map, plus detections
robot_model:          # the robot the plan is for (vista.sim.RobotModel; camera height / pitch from the last camera)
  max_speed: 0.5
  max_yaw_rate: 1.0
  radius: 0.25

hydra:
  run:
    dir: outputs/replay/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
