# The PX4 offboard bridge (vista.robot.px4.OffboardBridge) in wall-clock time. With
# fake_vehicle: true a fake PX4 vehicle (vista.robot.fake_vehicle) is started on loopback and
# flown over real MAVLink; with false the bridge connects to `bridge.url` (PX4 SITL:
# udpin:0.0.0.0:14540, a flight controller on USB: /dev/ttyACM0).
name: mavlink
fake_vehicle: true
arm: ${.fake_vehicle}   # arm + OFFBOARD + take off on start: never by default for a real vehicle
takeoff_timeout: 20.0   # s to reach the start altitude
bridge:                 # vista.robot.px4.BridgeConfig
  url: udpin:127.0.0.1:0          # port 0: a free port (fake vehicle); PX4 SITL: udpin:0.0.0.0:14540
  rate_hz: 20.0                   # setpoint stream (PX4 leaves offboard below 2 Hz)
  heartbeat_hz: 1.0
  state_rate_hz: 50.0             # LOCAL_POSITION_NED / ATTITUDE asked of the vehicle
  state_timeout: 0.5              # s: older vehicle state -> hold
  heartbeat_timeout: 1.5          # s: PX4 heartbeats at 1 Hz
  planner_timeout: 0.5            # s: no planner call while tracking -> hold
  geofence: null                  # [[xmin, ymin, zmin], [xmax, ymax, zmax]] ENU m; null: the scene's bounds when given
  altitude: null                  # m, z of (x, y, yaw) waypoints; null: the caller's height (the camera height)
  lookahead: 0.5                  # m, pure pursuit along the trajectory
  tolerance: 0.15                 # m, goal reached
  yaw_tolerance: 0.1              # rad
  connect_timeout: 10.0
  command_timeout: 1.0
  command_retries: 3
  prestream: 1.0                  # s of setpoints before asking for OFFBOARD
  source_system: 245
  source_component: 191
vehicle:                # vista.robot.fake_vehicle.FakeVehicle (fake_vehicle: true)
  max_speed: 0.5        # m/s, the simulated robot's limit
  max_vertical_speed: 1.0
  max_yaw_rate: 1.0
  gain: 2.0
  yaw_gain: 3.0
  state_rate_hz: 30.0
  offboard_loss_timeout: 1.0
