"""Live ROS 2 nodes over the library (optional extra: ``pip install -e .[ros]``).

Nothing in ``lego_slam`` imports this package, and its modules import
cleanly without ``rclpy`` (ROS imports are guarded; using a node without
``rclpy`` raises :class:`~lego_slam.ros2.runtime.ROSUnavailableError`).

* :mod:`.live_icp`, :mod:`.live_grid` — the offline algorithms one message at a time (no ROS);
* :mod:`.runtime` — rclpy availability, loopback-only environment, node spinning helpers;
* :mod:`.qos` — QoS profiles of real drivers (sensor data, latched map);
* :mod:`.convert` — numpy ↔ ROS messages;
* :mod:`.tf` — TF through ``tf2_ros`` when present, else ``geometry_msgs/TransformStamped`` topics;
* :mod:`.icp_node`, :mod:`.grid_node`, :mod:`.aruco_node`, :mod:`.bag_player` — the nodes;
* ``launch/`` — launch files for a native ROS 2 install.
"""
