"""Launch files for a native ROS 2 install: ``live_slam_launch.py`` (the live SLAM nodes, the bag player)
and ``lego_driver_launch.py`` (the robot side: ``lego_driver``, lidar, teleop, RViz2, a recording).

Named ``*_launch.py`` rather than ``*.launch.py`` so that they are ordinary
modules (the test run imports every module of the package).
"""
