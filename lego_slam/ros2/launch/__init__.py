"""Launch files for a native ROS 2 install (``ros2 launch lego_slam/ros2/launch/live_slam_launch.py``).

Named ``*_launch.py`` rather than ``*.launch.py`` so that they are ordinary
modules (the test run imports every module of the package).
"""
