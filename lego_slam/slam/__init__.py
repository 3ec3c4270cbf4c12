"""The whole lidar SLAM pipeline: front end (lidar or wheel odometry) → pose graph → map → outputs.

* :mod:`lego_slam.slam.pipeline` — :func:`run_slam` over a recording (what ``lego-slam slam`` calls).
* :mod:`lego_slam.slam.output` — a SLAM run as a ROS 2 bag for RViz2 / Foxglove.

The pose-graph back end itself is :mod:`lego_slam.posegraph`.
"""
