"""ROS 2 message definitions that VISTA reads and writes, as ROS 2 `.msg` text.

The MCAP `ros2` profile stores one schema per message type: its `.msg` text followed by the
text of every message it uses, each after a separator line of 80 `=` and a `MSG: pkg/Name`
line (the "concatenated msg definition" that rosbag2 writes and that Foxglove, `ros2 bag` and
mcap-ros2-support parse). No ROS installation is needed: the definitions of the standard
messages used here are written out below, field by field as ROS 2 (Humble and later) defines
them.

    schema_text("sensor_msgs/msg/Image")   # the text to register with mcap_ros2.writer.Writer
    MESSAGE_TYPES                          # every type with a definition here
"""

from __future__ import annotations

import re

SEPARATOR = "=" * 80

# Field lists of each message (type, name[, default]); a type without a package belongs to the
# message's own package, as in .msg files.
_DEFINITIONS: dict[str, str] = {
    "builtin_interfaces/Time": """\
# Time since the epoch (or since the start of simulated time).
int32 sec
uint32 nanosec
""",
    "std_msgs/Header": """\
# Stamp and coordinate frame of the data in a message.
builtin_interfaces/Time stamp
string frame_id
""",
    "sensor_msgs/Image": """\
# An uncompressed image; rows are `step` bytes apart, pixels are `encoding` (e.g. rgb8, 16UC1).
std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
""",
    "sensor_msgs/CompressedImage": """\
# A compressed image; `format` names the codec (jpeg, png) and may name the raw encoding.
std_msgs/Header header
string format
uint8[] data
""",
    "sensor_msgs/RegionOfInterest": """\
# A sub-window of the full-resolution image.
uint32 x_offset
uint32 y_offset
uint32 height
uint32 width
bool do_rectify
""",
    "sensor_msgs/CameraInfo": """\
# Calibration of a camera: intrinsics k, distortion d of `distortion_model`, rectification r
# and projection p (row-major).
std_msgs/Header header
uint32 height
uint32 width
string distortion_model
float64[] d
float64[9] k
float64[9] r
float64[12] p
uint32 binning_x
uint32 binning_y
RegionOfInterest roi
""",
    "geometry_msgs/Point": """\
float64 x
float64 y
float64 z
""",
    "geometry_msgs/Quaternion": """\
float64 x 0
float64 y 0
float64 z 0
float64 w 1
""",
    "geometry_msgs/Vector3": """\
float64 x
float64 y
float64 z
""",
    "geometry_msgs/Pose": """\
# Position and orientation of a frame.
Point position
Quaternion orientation
""",
    "geometry_msgs/PoseStamped": """\
# A pose in the frame header.frame_id.
std_msgs/Header header
Pose pose
""",
    "geometry_msgs/PoseWithCovariance": """\
# Row-major 6x6 covariance of (x, y, z, rotation about x, y, z).
Pose pose
float64[36] covariance
""",
    "geometry_msgs/Twist": """\
Vector3 linear
Vector3 angular
""",
    "geometry_msgs/TwistWithCovariance": """\
Twist twist
float64[36] covariance
""",
    "geometry_msgs/Transform": """\
Vector3 translation
Quaternion rotation
""",
    "geometry_msgs/TransformStamped": """\
# The pose of child_frame_id in header.frame_id.
std_msgs/Header header
string child_frame_id
Transform transform
""",
    "nav_msgs/Odometry": """\
# Pose of child_frame_id in header.frame_id; twist in child_frame_id.
std_msgs/Header header
string child_frame_id
geometry_msgs/PoseWithCovariance pose
geometry_msgs/TwistWithCovariance twist
""",
    "tf2_msgs/TFMessage": """\
geometry_msgs/TransformStamped[] transforms
""",
}

_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
               "int32", "uint32", "int64", "uint64", "string", "wstring"}

MESSAGE_TYPES = tuple(sorted(f"{name.split('/')[0]}/msg/{name.split('/')[1]}" for name in _DEFINITIONS))


def _short(name: str) -> str:
    """"sensor_msgs/msg/Image" or "sensor_msgs/Image" -> "sensor_msgs/Image"."""
    parts = name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return f"{parts[0]}/{parts[2]}"
    if len(parts) == 2:
        return name
    raise ValueError(f"message type: expected 'pkg/msg/Name' or 'pkg/Name', got {name!r}")


def dependencies(name: str) -> list[str]:
    """The message types used by `name`, depth first in order of first use (as rosbag2 lists them)."""
    order: list[str] = []

    def visit(short: str) -> None:
        package = short.split("/")[0]
        for line in _DEFINITIONS[short].splitlines():
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            field_type = re.sub(r"\[.*\]$", "", line.split()[0])
            if field_type in _PRIMITIVES:
                continue
            qualified = field_type if "/" in field_type else f"{package}/{field_type}"
            if qualified not in order:
                order.append(qualified)
                visit(qualified)

    visit(_short(name))
    return order


def schema_text(name: str) -> str:
    """The concatenated ROS 2 msg definition of `name` ("sensor_msgs/msg/Image")."""
    short = _short(name)
    if short not in _DEFINITIONS:
        raise ValueError(f"message type: no definition for {name!r}; known: {list(MESSAGE_TYPES)}")
    parts = [_DEFINITIONS[short].rstrip("\n")]
    for dependency in dependencies(short):
        parts.append(f"{SEPARATOR}\nMSG: {dependency}\n{_DEFINITIONS[dependency].rstrip(chr(10))}")
    return "\n".join(parts) + "\n"
