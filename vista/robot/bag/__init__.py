"""ROS 2 bags in MCAP without ROS: read posed RGB-D frames, write the simulator's runs.

    frames, report = read_bag("run.mcap", BagTopics(), dataset=StreamingDataset())
    with BagWriter("sim.mcap", BagTopics(labels="/camera/labels/image_raw")) as bag:
        bag.write_frame(frame, base_pose=[x, y, 0, 0, 0, yaw])

Reading (`BagReader`, `read_bag`) streams the file record by record (mcap's StreamReader, no
summary needed, so a bag whose recorder died still reads up to its last complete chunk) and
decodes with mcap-ros2-support. Topics (`BagTopics`; defaults are a RealSense-style RGB-D camera
plus odometry):
- colour: sensor_msgs/Image (rgb8, bgr8, rgba8, bgra8 (alpha ignored), mono8) or
  sensor_msgs/CompressedImage (jpeg, png);
- depth, registered to the colour image (same size and camera): Image 16UC1 (millimetres) or
  32FC1 (metres; NaN, inf and values <= 0 become 0 = no depth), or a 16-bit png CompressedImage
  (millimetres);
- camera_info: sensor_msgs/CameraInfo; K with plumb_bob / equidistant distortion is undistorted
  on load as the datasets do (vista.data.undistort; the new K keeps size and principal point);
- pose: geometry_msgs/PoseStamped or nav_msgs/Odometry (pose of `child_frame_id`, or
  `pose_frame` for PoseStamped, in header.frame_id), or null to take the camera pose from TF;
- tf / tf_static: tf2_msgs/TFMessage; the camera pose is the chain world -> ... -> camera frame
  (the image's header.frame_id unless `camera_frame` is set), each dynamic link matched by
  nearest stamp. The camera frame is a ROS optical frame (REP 103: x right, y down, z forward,
  i.e. OpenCV, so the chain is the OpenCV c2w); `camera_axes: flu` says it is a body-style
  frame (x forward, y left, z up) instead. The world is z up (REP 103 ENU), as the project's.
- labels (simulator bags only): Image mono8 / mono16 / 16UC1 / 32SC1 label ids; when this topic
  is absent the frames carry no labels (one warning).

Matching: every colour image is one frame; depth, pose and every dynamic TF link are matched by
nearest header stamp within `tolerance` seconds; the camera info is the one nearest in stamp
(calibration does not move). A frame is decided once every stream has passed its stamp by the
tolerance (or at the end of the file), so frames are produced while the file is read.
Images without a match are dropped, counted by reason in `BagReport.dropped` and warned about.

Errors (`BagError` and subclasses): a configured topic missing from the bag, a topic of the
wrong message type, an unknown image encoding or compressed format, streams that never overlap
in time (no frame at all: the error names the topics and their stamp ranges), and a truncated or
corrupt file (`BagReadError`: says how many messages were read; the frames decided before the
damage are in `error.frames` and were already streamed out).

Writing (`BagWriter`) uses the same topics with the standard message definitions of
vista.robot.ros2_msgs, so the files open in `ros2 bag`, Foxglove and this reader: rgb8 colour,
16UC1 (default) or 32FC1 depth, 16UC1 labels, CameraInfo (plumb_bob, zero distortion), Odometry
of base_link in odom with twist by finite differences, /tf (odom -> base_link -> camera_link)
and /tf_static (camera_link -> the optical frame). The label table goes into an MCAP metadata
record named "vista.labels".
"""


from vista.robot.bag.decode import camera_from_info, decode_color, decode_depth, decode_labels
from vista.robot.bag.reader import BagReader, read_bag
from vista.robot.bag.tf import quaternion_xyzw
from vista.robot.bag.topics import (
    COLOR_ENCODINGS, COMPRESSED_TYPE, DEPTH_ENCODINGS, IMAGE_TYPE, INFO_TYPE, LABEL_ENCODINGS, LABELS_METADATA,
    ODOM_TYPE, POSE_TYPE, TF_TYPE, BagError, BagReadError, BagReport, BagTopics,
)
from vista.robot.bag.writer import BagWriter, base_pose_below, pose6_matrix, write_bag

__all__ = [
    "COLOR_ENCODINGS",
    "COMPRESSED_TYPE",
    "DEPTH_ENCODINGS",
    "IMAGE_TYPE",
    "INFO_TYPE",
    "LABELS_METADATA",
    "LABEL_ENCODINGS",
    "ODOM_TYPE",
    "POSE_TYPE",
    "TF_TYPE",
    "BagError",
    "BagReadError",
    "BagReader",
    "BagReport",
    "BagTopics",
    "BagWriter",
    "base_pose_below",
    "camera_from_info",
    "decode_color",
    "decode_depth",
    "decode_labels",
    "pose6_matrix",
    "quaternion_xyzw",
    "read_bag",
    "write_bag",
]
