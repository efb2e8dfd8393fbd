# The Spot-style waypoint adapter (vista.robot.spot.SpotAdapter). client: simulated runs a
# simulated Spot on a simulated clock; client: bosdyn needs the optional SDK
# (pip install 'vista[spot]') and a prepared robot passed as make_robot(..., spot_robot=robot).
# Every parameter and its default is a field of vista.robot.factory.SpotRobotConfig: the
# adapter's (SpotConfig: max_speed, max_yaw_rate, tolerance, yaw_tolerance, end_slack), `client`,
# and `simulated` (SimulatedSpotConfig: max_speed, max_yaw_rate, gain, step, height).
defaults:
  - /schema/robot_spot@_here_
  - _self_

name: spot
