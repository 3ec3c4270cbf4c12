"""A simulated LEGO EV3 robot in a world file, recorded like the real one.

Submodules (import them directly; this package imports nothing heavy):

- :mod:`lego_slam.sim.world` — world YAML files: walls, obstacles, ArUco markers.
- :mod:`lego_slam.sim.params` — robot, gyro and lidar parameter dataclasses.
- :mod:`lego_slam.sim.robot` — differential drive, wheel encoders, EV3 gyro, driver odometry.
- :mod:`lego_slam.sim.teleop` — teleop-style driving commands for the scenarios.
- :mod:`lego_slam.sim.lidar` — Hokuyo URG ray casting with datasheet noise.
- :mod:`lego_slam.sim.camera` — RealSense D435 colour camera rendering markers.
- :mod:`lego_slam.sim.record` — the whole simulation written as a ROS 2 bag.
"""
