# The simulated robot (vista.robot.sim_robot.SimulatedRobot): the scene's RobotModel driven by a
# PathFollower, collision-checked against the scene, in simulated time. Every parameter and its
# default is a field of vista.robot.sim_robot.SimRobotConfig (step, tolerance, gain, yaw_gain,
# yaw_tolerance); this file starts from them (robot.step=0.02 changes one).
defaults:
  - /schema/robot_sim@_here_
  - _self_

name: sim
