# ROBOTIS TurtleBot3 Waffle / Waffle Pi, as its ROS 2 driver (turtlebot3_node) publishes it:
# odom -> base_footprint -> base_link -> base_scan, /joint_states with
# wheel_left_joint / wheel_right_joint (radians), /odom from the robot.
# Geometry: ROBOTIS' published values (wheel radius 0.033 m, wheel separation 0.287 m).
# A robot profile (lego_slam.io.robots), not a simulator robot file.
name: turtlebot3_waffle
description: ROBOTIS TurtleBot3 Waffle / Waffle Pi (Dynamixel XM430 wheels, LDS laser)
robot:
  wheel_radius: 0.033
  track_width: 0.287
  ticks_per_rev: 4096        # XM430-W210 encoder
joints:
  left: wheel_left_joint
  right: wheel_right_joint
