# The Spot-style waypoint adapter (vista.robot.spot.SpotAdapter). client: simulated runs a
# simulated Spot on a simulated clock; client: bosdyn needs the optional SDK
# (pip install 'vista[spot]') and a prepared robot passed as make_robot(..., spot_robot=robot).
name: spot
client: simulated
max_speed: 0.5        # m/s used to time the SE2 trajectory
max_yaw_rate: 0.8     # rad/s
tolerance: 0.1        # m, goal reached
yaw_tolerance: 0.1    # rad
end_slack: 3.0        # s added to the trajectory's duration for its end time
simulated:            # vista.robot.spot.SimulatedSpotClient
  max_speed: 1.6
  max_yaw_rate: 1.5
  gain: 3.0
  step: 0.02
