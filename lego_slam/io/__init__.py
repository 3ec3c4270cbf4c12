"""Reading and writing recordings: ROS 2 bags, ROS 1 bags, CARMEN and BreezySLAM logs."""
