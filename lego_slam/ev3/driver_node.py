"""``lego_driver``: the ROS 2 node between ``/cmd_vel`` and the EV3 brick (real or simulated).

Subscribes ``/cmd_vel`` (``geometry_msgs/Twist``, e.g. from
``teleop_twist_keyboard``: ``linear.x`` m/s, ``angular.z`` rad/s) and hands it
to an :class:`~lego_slam.ev3.client.EV3Client` (speed and acceleration
limits, keepalive, reconnects).  Every STATE of the brick becomes, like the
simulated bags (:mod:`lego_slam.sim.record`):

=================  ========================  ============================================
``/joint_states``  sensor_msgs/JointState    ``left_wheel_joint``, ``right_wheel_joint``: rad, rad/s
``/odom``          nav_msgs/Odometry         ``odom`` → ``base_link``, nominal-geometry dead reckoning
``/imu``           sensor_msgs/Imu           ``imu_link``: gyro yaw (orientation) and yaw rate
TF                 odom → base_link          ``tf2_ros`` when importable, else ``/lego_slam/tf``
=================  ========================  ============================================

TF goes through :class:`lego_slam.ros2.tf.TransformSink`, like the kit's other
nodes: a normal ``/tf`` on a native ROS 2 install; with the PyPI rclpy (no
``tf2_msgs``/``tf2_ros``) one ``geometry_msgs/TransformStamped`` per message
on ``/lego_slam/tf``.

Parameters (ROS parameters, ``-p name:=value``): see :data:`DRIVER_DEFAULTS`.
``cmd_timeout`` > 0 zeroes the command when ``/cmd_vel`` has been silent that
long; the default 0 keeps the last command, as ``teleop_twist_keyboard``
publishes only on key presses (the brick's watchdog still guards the link).

rclpy is imported lazily: the module imports without ROS.
"""

from __future__ import annotations

import functools
import logging
import time

from ..core import geometry as geo
from ..ros2.convert import to_stamp
from ..ros2.runtime import INSTALL_HINT, ROSUnavailableError
from ..ros2.tf import TransformSink
from . import convert as cov  # the covariances of the simulated bags (as `lego-slam ev3 record` writes)
from .client import EV3Client, Limits
from .convert import Sample, StateConverter
from .protocol import DEFAULT_PORT

LOG = logging.getLogger("lego_slam.ev3.driver")
JOINT_NAMES = ["left_wheel_joint", "right_wheel_joint"]

DRIVER_DEFAULTS = {
    "host": "ev3dev.local",  # the brick's address
    "port": DEFAULT_PORT,
    "max_speed": 0.3,  # m/s
    "max_turn_rate": 2.0,  # rad/s
    "accel": 0.5,  # m/s^2
    "turn_accel": 3.0,  # rad/s^2
    "cmd_rate": 20.0,  # CMD frames per second (the keepalive)
    "silence_timeout": 0.5,  # s without a STATE before the link counts as lost
    "reconnect_delay": 0.5,  # s
    "cmd_timeout": 0.0,  # s without /cmd_vel before stopping (0: keep the last command)
    "wheel_radius": 0.0,  # m; 0: the brick's nominal value (WELCOME)
    "track_width": 0.0,  # m; 0: the brick's nominal value
    "odom_frame": "odom",
    "base_frame": "base_link",
    "imu_frame": "imu_link",
    "publish_tf": True,
}


@functools.cache
def _make_node_class():
    try:
        from rclpy.node import Node  # optional ROS 2 extra

        from ..ros2.params import declared  # scipy: slow to import
    except ImportError as exc:
        raise ROSUnavailableError(f"lego_driver needs rclpy ({exc}): {INSTALL_HINT}") from None

    class LegoDriver(Node):
        """The ``lego_driver`` node; ``overrides`` replace :data:`DRIVER_DEFAULTS` (before ROS parameters)."""

        def __init__(self, *, context=None, **overrides) -> None:
            super().__init__("lego_driver", context=context)
            from geometry_msgs.msg import Twist  # optional ROS 2 extra
            from nav_msgs.msg import Odometry  # optional ROS 2 extra
            from sensor_msgs.msg import Imu, JointState  # optional ROS 2 extra

            unknown = sorted(set(overrides) - set(DRIVER_DEFAULTS))
            if unknown:
                raise ValueError(
                    f"unknown lego_driver parameter(s) {unknown}; known: {sorted(DRIVER_DEFAULTS)}"
                )
            self.params = p = declared(self, {k: overrides.get(k, v) for k, v in DRIVER_DEFAULTS.items()})
            self.client = EV3Client(
                p["host"], int(p["port"]),
                limits=Limits(p["max_speed"], p["max_turn_rate"], p["accel"], p["turn_accel"]),
                cmd_rate=p["cmd_rate"], silence_timeout=p["silence_timeout"],
                reconnect_delay=p["reconnect_delay"], name="lego_driver",
            )  # fmt: skip
            self.converter: StateConverter | None = None
            self.link_up = False
            self.published = 0
            self._watchdog = False
            self._last_cmd = time.monotonic()
            self._moving_cmd = False
            self.pub_joints = self.create_publisher(JointState, "/joint_states", 50)
            self.pub_odom = self.create_publisher(Odometry, "/odom", 50)
            self.pub_imu = self.create_publisher(Imu, "/imu", 50)
            self._tf = TransformSink(self) if p["publish_tf"] else None
            self.sub = self.create_subscription(Twist, "/cmd_vel", self._on_cmd_vel, 10)
            self.timer = self.create_timer(0.01, self._pump)
            self.client.start()
            self.get_logger().info(f"lego_driver: connecting to the brick at {p['host']}:{int(p['port'])}")

        def _on_cmd_vel(self, msg) -> None:
            self._last_cmd = time.monotonic()
            self._moving_cmd = msg.linear.x != 0.0 or msg.angular.z != 0.0
            self.client.set_twist(float(msg.linear.x), float(msg.angular.z))

        def _pump(self) -> None:
            up = self.client.connected.is_set()
            if up != self.link_up:
                self.link_up = up
                if up:
                    g = self.client.geometry
                    self.get_logger().info(
                        f"brick {g['name']!r} connected: wheel radius {g['wheel_radius']:.4f} m, "
                        f"track {g['track_width']:.4f} m, {g['state_rate_hz']:.0f} Hz"
                    )
                else:
                    self.get_logger().warning("lost the brick: command reset to zero, reconnecting")
            if self.converter is None:
                if self.client.geometry is None:
                    return
                g = dict(self.client.geometry)
                for key in ("wheel_radius", "track_width"):
                    if self.params[key] > 0:
                        g[key] = float(self.params[key])
                self.converter = StateConverter(g)
            timeout = self.params["cmd_timeout"]
            if timeout > 0 and self._moving_cmd and time.monotonic() - self._last_cmd > timeout:
                self.get_logger().warning(f"/cmd_vel silent for {timeout:.2f} s: stopping")
                self.client.set_twist(0.0, 0.0)
                self._moving_cmd = False
            for state in self.client.states():
                self.publish(self.converter.update(state))

        def publish(self, s: Sample) -> None:
            from nav_msgs.msg import Odometry  # optional ROS 2 extra
            from sensor_msgs.msg import Imu, JointState  # optional ROS 2 extra

            p = self.params
            stamp = to_stamp(s.stamp)
            js = JointState()
            js.header.stamp = stamp
            js.name = list(JOINT_NAMES)
            js.position = [float(v) for v in s.joint_positions]
            js.velocity = [float(v) for v in s.joint_velocities]
            self.pub_joints.publish(js)

            q = geo.quat_from_yaw(float(s.pose[2]))
            od = Odometry()
            od.header.stamp = stamp
            od.header.frame_id = p["odom_frame"]
            od.child_frame_id = p["base_frame"]
            od.pose.pose.position.x, od.pose.pose.position.y = float(s.pose[0]), float(s.pose[1])
            o = od.pose.pose.orientation
            o.x, o.y, o.z, o.w = (float(v) for v in q)
            od.pose.covariance = [float(v) for v in cov.ODOM_POSE_COV.ravel()]
            od.twist.twist.linear.x, od.twist.twist.angular.z = float(s.velocity[0]), float(s.velocity[2])
            od.twist.covariance = [float(v) for v in cov.ODOM_TWIST_COV.ravel()]
            self.pub_odom.publish(od)

            imu = Imu()
            imu.header.stamp = stamp
            imu.header.frame_id = p["imu_frame"]
            o = imu.orientation
            o.x, o.y, o.z, o.w = (float(v) for v in geo.quat_from_yaw(s.gyro_yaw))
            imu.orientation_covariance = [float(v) for v in cov.IMU_ORIENTATION_COV.ravel()]
            imu.angular_velocity.z = s.gyro_rate
            imu.angular_velocity_covariance = [float(v) for v in cov.IMU_ANGULAR_VELOCITY_COV.ravel()]
            imu.linear_acceleration_covariance = [float(v) for v in cov.IMU_NO_ACCELERATION]
            self.pub_imu.publish(imu)

            if self._tf is not None:
                self._tf.send(stamp, p["odom_frame"], p["base_frame"], geo.transform_from_se2(s.pose))
            if s.watchdog and not self._watchdog:
                self.get_logger().warning("the brick's watchdog stopped the motors (the link was silent)")
            self._watchdog = s.watchdog
            self.published += 1

        def destroy_node(self) -> None:
            self.client.stop()
            super().destroy_node()

    return LegoDriver


def make_driver(*, context=None, **overrides):
    """Create the ``lego_driver`` node (rclpy must be initialised); see :data:`DRIVER_DEFAULTS`."""
    return _make_node_class()(context=context, **overrides)


def main(argv: list[str] | None = None, **overrides) -> int:
    """Run ``lego_driver`` until Ctrl-C (``argv``: ROS arguments, e.g. ``--ros-args -p host:=ev3dev``)."""
    try:
        import rclpy  # optional ROS 2 extra
    except ImportError as exc:
        raise ROSUnavailableError(f"lego_driver needs rclpy ({exc}): {INSTALL_HINT}") from None

    rclpy.init(args=argv)
    node = None
    try:
        node = make_driver(**overrides)
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    import sys

    raise SystemExit(main(sys.argv))
