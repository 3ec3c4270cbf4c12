"""ROS 2 launch file: the kit's live nodes (and optionally the bag player and RViz2) on a native ROS 2 install.

Usage (``/opt/ros/jazzy`` sourced, the kit installed so that ``lego-slam`` is on PATH)::

    ros2 launch lego_slam/ros2/launch/live_slam_launch.py                       # on the robot's topics
    ros2 launch lego_slam/ros2/launch/live_slam_launch.py bag:=data/bags/room_loop rate:=1.0
    ros2 launch lego_slam/ros2/launch/live_slam_launch.py aruco:=true rviz:=true

Arguments: ``bag`` (a recording to play; empty: use the live topics),
``rate``, ``icp``/``map``/``aruco`` (start that node, default icp and map),
``rviz`` (start RViz2 with fixed frame ``odom``).  The nodes are started as
``lego-slam ros NODE`` processes (the kit is a pip package, not an ament one).
Everything ROS is imported inside :func:`generate_launch_description`, so the
file imports without ROS.
"""


def generate_launch_description():
    from launch import LaunchDescription  # optional ROS 2 extra
    from launch.actions import DeclareLaunchArgument, ExecuteProcess  # optional ROS 2 extra
    from launch.conditions import IfCondition  # optional ROS 2 extra
    from launch.substitutions import LaunchConfiguration, PythonExpression  # optional ROS 2 extra

    bag, rate = LaunchConfiguration("bag"), LaunchConfiguration("rate")

    def node(kind, *params, condition):
        cmd = ["lego-slam", "ros", kind]
        for p in params:
            cmd += ["-p", p]
        return ExecuteProcess(cmd=cmd, output="screen", condition=IfCondition(condition))

    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "bag", default_value="", description="recording to play (empty: live topics)"
            ),
            DeclareLaunchArgument("rate", default_value="1.0", description="bag playback speed factor"),
            DeclareLaunchArgument("icp", default_value="true", description="start icp_odometry"),
            DeclareLaunchArgument("map", default_value="true", description="start grid_mapper on /odom_icp"),
            DeclareLaunchArgument("aruco", default_value="false", description="start aruco_slam"),
            DeclareLaunchArgument(
                "rviz", default_value="false", description="start rviz2 (fixed frame odom)"
            ),
            node("icp", condition=LaunchConfiguration("icp")),
            node("map", "pose_topic:=/odom_icp", condition=LaunchConfiguration("map")),
            node("aruco", condition=LaunchConfiguration("aruco")),
            ExecuteProcess(
                cmd=["lego-slam", "ros", "play", bag, "--rate", rate],
                output="screen",
                condition=IfCondition(PythonExpression(["'", bag, "' != ''"])),
            ),
            ExecuteProcess(
                cmd=["rviz2", "-f", "odom"],
                output="screen",
                condition=IfCondition(LaunchConfiguration("rviz")),
            ),
        ]
    )
