# The simulated robot (vista.robot.sim_robot.SimulatedRobot): the scene's RobotModel driven by a
# PathFollower, collision-checked against the scene, in simulated time.
name: sim
step: 0.05            # s, longest integration step inside advance(dt)
tolerance: 0.1        # m, waypoint switching distance
gain: 2.0             # 1/s, position gain (saturated by the model's speed limit)
yaw_gain: 2.0         # 1/s
yaw_tolerance: 0.05   # rad, final heading
