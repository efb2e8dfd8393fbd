# The PX4 offboard bridge (vista.robot.px4.OffboardBridge) in wall-clock time. With
# fake_vehicle: true (the default) a fake PX4 vehicle (vista.robot.fake_vehicle) is started on
# loopback and flown over real MAVLink; with false the bridge connects to `bridge.url` (PX4 SITL:
# udpin:0.0.0.0:14540, a flight controller on USB: /dev/ttyACM0). Every parameter and its default
# is a field of vista.robot.factory.MavlinkRobotConfig (fake_vehicle, arm, takeoff_timeout),
# `bridge` of vista.robot.px4.BridgeConfig, `vehicle` of vista.robot.fake_vehicle.FakeVehicleConfig;
# `bridge.geofence` (null) is the scene's bounds grown by 0.5 m when a scene is given (make_robot).
# Below: what this robot changes for the fake vehicle on loopback.
defaults:
  - /schema/robot_mavlink@_here_
  - _self_

name: mavlink
arm: ${.fake_vehicle}   # arm + OFFBOARD + take off on start: never by default for a real vehicle
bridge:
  url: udpin:127.0.0.1:0  # port 0: a free port (fake vehicle); PX4 SITL: udpin:0.0.0.0:14540
  altitude: null          # m, z of (x, y, yaw) waypoints; null: the caller's height (the robot's camera height)
  lookahead: 0.5          # m, pure pursuit along the trajectory
vehicle:                  # the fake vehicle (fake_vehicle: true)
  max_speed: 0.5          # m/s, the simulated robot's limit
  max_yaw_rate: 1.0
