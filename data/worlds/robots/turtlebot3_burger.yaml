# ROBOTIS TurtleBot3 Burger, as its ROS 2 driver (turtlebot3_node) publishes it:
# odom -> base_footprint -> base_link -> base_scan (LDS), /joint_states with
# wheel_left_joint / wheel_right_joint (radians), /odom from the robot.
# Geometry: ROBOTIS' published values (wheel radius 0.033 m; wheels at
# y = +-0.080 m in turtlebot3_burger's model, i.e. 0.160 m apart).
# A robot profile (lego_slam.io.robots), not a simulator robot file.
name: turtlebot3_burger
description: ROBOTIS TurtleBot3 Burger (Dynamixel XL430 wheels, LDS laser)
robot:
  wheel_radius: 0.033
  track_width: 0.160
  ticks_per_rev: 4096        # XL430-W250 encoder
joints:
  left: wheel_left_joint
  right: wheel_right_joint
