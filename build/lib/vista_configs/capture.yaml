# Scripted capture of a simulated scene, written as a nerfstudio folder plus run.rrd.
#   python -m experiments.capture scene=hard seed=3 out=captures/hard3
#   python -m experiments.capture scene.layout.target=ladder scene.layout.distance=close
defaults:
  - scene: default
  - _self_

seed: 0             # scene generation and capture jitter
out: null           # output folder; null = the Hydra run directory
device: null        # "cpu", "cuda:0"; null = vista.device.default()
capture:
  num_frames: 30
  width: 160
  height: 120
  fov_deg: 70.0     # horizontal field of view, degrees
depth_sensor:       # optional depth-camera model (off: exact depth)
  enabled: false
  noise_std_per_m: 0.01   # sigma = k * depth
  dropout: 0.0            # probability of a missing pixel
  max_range: 10.0         # metres
  seed: 0
rerun: true         # also write run.rrd (scene mesh, cameras, trajectory)
bag:                # also write the frames as a ROS 2 bag in MCAP (vista.robot.bag), for experiments.replay
  enabled: true
  file: capture.mcap
  depth_encoding: 16UC1   # 16UC1 (millimetres) | 32FC1 (metres)
  topics:
    image: /camera/color/image_raw
    depth: /camera/aligned_depth_to_color/image_raw
    camera_info: /camera/color/camera_info
    pose: /odom                       # nav_msgs/Odometry of base_link in odom (also on /tf)
    tf: /tf
    tf_static: /tf_static
    labels: /camera/labels/image_raw  # ground-truth label ids (16UC1)

hydra:
  run:
    dir: outputs/capture/${scene.name}_${seed}_${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
