"""ROS 2 launch file: the robot side — ``lego_driver`` (and optionally the lidar, the mounts, teleop, RViz2, a bag).

Usage (``/opt/ros/jazzy`` sourced, the kit installed so that ``lego-slam`` is on PATH)::

    ros2 launch lego_slam/ros2/launch/lego_driver_launch.py                         # brick at ev3dev.local
    ros2 launch lego_slam/ros2/launch/lego_driver_launch.py host:=192.168.1.42 lidar:=true rviz:=true
    ros2 launch lego_slam/ros2/launch/lego_driver_launch.py sim:=true teleop:=true  # rehearse: simulated brick
    ros2 launch lego_slam/ros2/launch/lego_driver_launch.py lidar:=true record:=my_room

Arguments:

* ``host``, ``port`` — the brick (``sim:=true`` starts ``lego-slam ev3 sim-brick``
  on 127.0.0.1 instead and connects to it);
* ``max_speed``, ``max_turn_rate`` — the driver's limits (m/s, rad/s);
* ``lidar`` — start ``urg_node2`` (its own launch file, ``serial_port`` in its
  config) and publish the ``base_link → laser`` and ``base_link → imu_link``
  mounts given by ``laser_mount`` / ``imu_mount`` (``"x y z"`` metres, as
  ``static_transform_publisher --x --y --z``);
* ``teleop`` — ``teleop_twist_keyboard`` in its own ``xterm`` (it reads the keyboard);
* ``rviz`` — RViz2 with fixed frame ``odom``;
* ``record`` — a folder name: ``ros2 bag record`` of the topics the notebooks
  read (the layout of the bundled bags, ``docs/robot.md``).

The driver runs as ``lego-slam ev3 drive`` (the kit is a pip package, not an
ament one).  Everything ROS is imported inside
:func:`generate_launch_description`, so the file imports without ROS.
"""

RECORD_TOPICS = [
    "/scan", "/odom", "/joint_states", "/imu", "/tf", "/tf_static",
    "/camera/camera/color/image_raw/compressed", "/camera/camera/color/camera_info",
]  # fmt: skip


def generate_launch_description():
    from launch import LaunchDescription  # optional ROS 2 extra
    from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction  # optional ROS 2 extra
    from launch.conditions import IfCondition, UnlessCondition  # optional ROS 2 extra
    from launch.substitutions import LaunchConfiguration, PythonExpression  # optional ROS 2 extra

    arg = LaunchConfiguration

    def mounts(context):
        out = []
        for child, key in (("laser", "laser_mount"), ("imu_link", "imu_mount")):
            x, y, z = (float(v) for v in context.perform_substitution(arg(key)).split())
            cmd = ["ros2", "run", "tf2_ros", "static_transform_publisher", "--x", str(x), "--y", str(y),
                   "--z", str(z), "--frame-id", "base_link", "--child-frame-id", child]  # fmt: skip
            out.append(ExecuteProcess(cmd=cmd, output="screen"))
        return out

    limits = ["-p", ["max_speed:=", arg("max_speed")], "-p", ["max_turn_rate:=", arg("max_turn_rate")]]
    drive = ["lego-slam", "ev3", "drive", "--port", arg("port"), *limits]
    return LaunchDescription(
        [
            DeclareLaunchArgument("host", default_value="ev3dev.local", description="the brick's address"),
            DeclareLaunchArgument("port", default_value="8757", description="the brick's TCP port"),
            DeclareLaunchArgument("sim", default_value="false", description="simulated brick on 127.0.0.1"),
            DeclareLaunchArgument("max_speed", default_value="0.3", description="m/s"),
            DeclareLaunchArgument("max_turn_rate", default_value="2.0", description="rad/s"),
            DeclareLaunchArgument("lidar", default_value="false", description="urg_node2 + the mounts"),
            DeclareLaunchArgument("laser_mount", default_value="0.04 0.0 0.20", description="x y z, m"),
            DeclareLaunchArgument("imu_mount", default_value="-0.02 0.03 0.09", description="x y z, m"),
            DeclareLaunchArgument("teleop", default_value="false", description="teleop_twist_keyboard"),
            DeclareLaunchArgument("rviz", default_value="false", description="rviz2, fixed frame odom"),
            DeclareLaunchArgument("record", default_value="", description="bag folder to record"),
            ExecuteProcess(
                cmd=["lego-slam", "ev3", "sim-brick", "--port", arg("port")],
                output="screen",
                condition=IfCondition(arg("sim")),
            ),
            ExecuteProcess(
                cmd=[*drive[:3], "--host", arg("host"), *drive[3:]],
                output="screen",
                condition=UnlessCondition(arg("sim")),
            ),
            ExecuteProcess(
                cmd=[*drive[:3], "--host", "127.0.0.1", *drive[3:]],
                output="screen",
                condition=IfCondition(arg("sim")),
            ),
            ExecuteProcess(
                cmd=["ros2", "launch", "urg_node2", "urg_node2.launch.py"],
                output="screen",
                condition=IfCondition(arg("lidar")),
            ),
            OpaqueFunction(function=mounts, condition=IfCondition(arg("lidar"))),
            ExecuteProcess(
                cmd=[
                    "ros2",
                    "run",
                    "teleop_twist_keyboard",
                    "teleop_twist_keyboard",
                    "--ros-args",
                    "-p",
                    "speed:=0.15",
                    "-p",
                    "turn:=0.8",
                ],  # fmt: skip
                prefix="xterm -e",
                output="screen",
                condition=IfCondition(arg("teleop")),
            ),
            ExecuteProcess(cmd=["rviz2", "-f", "odom"], output="screen", condition=IfCondition(arg("rviz"))),
            ExecuteProcess(
                cmd=["ros2", "bag", "record", "-s", "mcap", "-o", arg("record"), *RECORD_TOPICS],
                output="screen",
                condition=IfCondition(PythonExpression(["'", arg("record"), "' != ''"])),
            ),
        ]
    )
