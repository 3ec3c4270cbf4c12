"""The live aruco_slam node on real rclpy over loopback: room_spin played into it gives the offline marker map."""

from __future__ import annotations

import numpy as np
import pytest
from ros2_support import own_process, require_ros

require_ros()


from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.node import Node  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from lego_slam.core import data  # noqa: E402
from lego_slam.core.geometry import transform_from_pos_quat  # noqa: E402
from lego_slam.io import open_recording  # noqa: E402
from lego_slam.marker_slam import build_marker_map, map_error, observe_recording, true_map  # noqa: E402
from lego_slam.ros2.aruco_node import ArucoSlamNode  # noqa: E402
from lego_slam.ros2.bag_player import BagPlayer  # noqa: E402
from lego_slam.ros2.harness import LiveSession  # noqa: E402
from lego_slam.ros2.qos import qos_profile  # noqa: E402
from lego_slam.ros2.tf import TransformSink  # noqa: E402
from lego_slam.sim.world import load_world  # noqa: E402

#: whole recordings or live ROS 2 processes: left out of ./kit test --quick
pytestmark = pytest.mark.slow

BAG = data.path("bags/room_spin")
TOPICS = ["/camera/camera/color/image_raw/compressed", "/camera/camera/color/camera_info", "/tf_static"]


def _markers(msg) -> dict[int, np.ndarray]:
    out = {}
    for m in msg.markers:
        if m.action == Marker.ADD and m.type == Marker.CUBE:
            p, q = m.pose.position, m.pose.orientation
            out[m.id] = transform_from_pos_quat(np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w]))
    return out


@own_process(timeout=120)
def test_live_marker_map_equals_offline():
    rec = open_recording(BAG)
    with LiveSession() as s:
        node = s.node(ArucoSlamNode, image_qos="reliable", qos_depth=400, map_period=2.0)
        arrays = s.collect("/aruco/markers", MarkerArray, qos=qos_profile("latched"))
        poses = s.collect("/aruco/pose", PoseStamped)
        s.node(BagPlayer, spin=False, bag=str(BAG), rate=3.0, reliable=True, wait_for_subscribers=1,
               topics=TOPICS).play()  # fmt: skip
        n = len(rec.image())
        assert s.wait_for(lambda: node.mapped_frames == n, timeout=90)
        assert s.wait_for(lambda: node.n_maps >= 2 and len(arrays) >= node.n_maps, timeout=10)
        live_obs = node.log.observations()
    # the same observations as offline (detection and IPPE pose are per frame) ...
    obs = observe_recording(rec, 0.12, "DICT_4X4_100")
    assert live_obs.n_frames == obs.n_frames == n and len(live_obs) == len(obs) > 1000
    for field in ("stamps", "frame", "ids", "corners", "T_cam_m", "error", "ambiguous", "T_base_cam"):
        np.testing.assert_array_equal(getattr(live_obs, field), getattr(obs, field), err_msg=field)
    # ... hence the offline (lego-slam markers) map, published as a MarkerArray in its z-up frame marker_map
    ref = build_marker_map(obs).map
    live = _markers(arrays[-1])
    # 47: marker 27, never larger than 4 px per grid cell, is left out
    assert sorted(live) == sorted(int(i) for i in ref.ids) and len(live) == 47
    for i, T in ref.as_dict().items():
        np.testing.assert_allclose(live[i], T, atol=1e-9)
    err = map_error(ref, true_map(load_world(data.path("worlds/room.yaml"))))
    assert err.position_rmse < 0.02
    # one name for the map's frame, offline and live: the marker map's own (z up on the first marker seen)
    assert ref.frame_id == "marker_map"
    assert {a.markers[-1].header.frame_id for a in arrays} == {ref.frame_id}
    # the base frame came from the TF tree (base_link: nothing moves it in these topics, and it is there)
    assert node.base == "base_link"
    np.testing.assert_allclose(node.log.T_base_cam, rec.tf.lookup("base_link", "camera_color_optical_frame"))
    # robot poses published while mapping (against the map of that moment, in its frame) follow the truth
    assert len(poses) > 30 and {p.header.frame_id for p in poses} == {ref.frame_id}
    st = np.array([p.header.stamp.sec + p.header.stamp.nanosec * 1e-9 for p in poses])
    xyz = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in poses])
    in_world = xyz @ err.T_true_est[:3, :3].T + err.T_true_est[:3, 3]
    truth = rec.ground_truth.interpolate(st).positions
    d = np.linalg.norm(in_world[:, :2] - truth[:, :2], axis=1)
    assert np.median(d) < 0.05, np.median(d)


@own_process()
def test_images_wait_for_a_camera_info_that_never_comes():
    with LiveSession() as s:
        node = s.node(ArucoSlamNode, camera_info_topic="/nobody_publishes_this", image_qos="reliable",
                      qos_depth=100, map_period=0.2, warn_period=0.3)  # fmt: skip
        arrays = s.collect("/aruco/markers", MarkerArray, qos=qos_profile("latched"))
        counts = s.node(BagPlayer, spin=False, bag=str(BAG), rate=2.0, duration=1.0, reliable=True,
                        wait_for_subscribers=1, topics=TOPICS[:1]).play()  # fmt: skip
        n = counts[TOPICS[0]]
        assert n == 15
        assert s.wait_for(lambda: node.n_images == n, timeout=5)
        s.wait_for(lambda: False, timeout=0.5)  # timers run: the node logs and keeps the images
        assert node.log is None and len(node.pending) == n and node.n_maps == 0 and arrays == []


@own_process(timeout=90)
def test_base_frame_and_camera_mount_from_a_tree_under_other_names():
    """A robot whose odometry moves ``chassis`` (no base_link, two roots) with the camera two links down.

    The base is found as offline: the frame ``odom`` moves.

    A second node told ``base_frame: nope`` (a frame the tree does not have) says so and
    publishes camera poses only, never a base pose through a guessed mount.
    """
    rec = open_recording(BAG)
    optical = "camera_color_optical_frame"
    T_chassis_link = rec.tf.lookup("base_link", "camera_link")
    T_link_optical = rec.tf.lookup("camera_link", optical)
    with LiveSession() as s:
        tree = TransformSink(s.node(Node, "robot_tf"), watch=False)
        tree.send(0.0, "chassis", "camera_link", T_chassis_link, static=True)
        tree.send(0.0, "camera_link", optical, T_link_optical, static=True)
        tree.send(0.0, "room", "charging_dock", np.eye(4), static=True)  # a second root: only odom tells
        for k in range(5):
            tree.send(float(k), "odom", "chassis", np.eye(4))
        node = s.node(ArucoSlamNode, image_qos="reliable", qos_depth=100, mount_wait=1.0)
        wrong = s.node(ArucoSlamNode, "aruco_wrong_base", base_frame="nope", image_qos="reliable",
                       qos_depth=100, mount_wait=0.5)  # fmt: skip
        s.wait_for(lambda: False, timeout=0.5)  # the nodes hear the tree's first /tf
        for k in range(5, 10):
            tree.send(float(k), "odom", "chassis", np.eye(4))
        s.node(BagPlayer, spin=False, bag=str(BAG), rate=1.0, duration=2.0, reliable=True,
               wait_for_subscribers=2, topics=TOPICS[:2]).play()  # fmt: skip
        assert s.wait_for(lambda: node.log is not None and wrong.log is not None, timeout=10)
    assert node.base == "chassis"
    np.testing.assert_allclose(node.log.T_base_cam, T_chassis_link @ T_link_optical, atol=1e-12)
    assert wrong.base is None and np.array_equal(wrong.log.T_base_cam, np.eye(4))


@own_process(timeout=90)
def test_without_tf_the_node_publishes_camera_poses_only():
    with LiveSession() as s:
        node = s.node(ArucoSlamNode, image_qos="reliable", qos_depth=400, map_period=0.5, mount_wait=0.3)
        cams = s.collect("/aruco/camera_pose", PoseStamped)
        poses = s.collect("/aruco/pose", PoseStamped)
        s.node(BagPlayer, spin=False, bag=str(BAG), rate=1.0, duration=4.0, reliable=True,
               wait_for_subscribers=1, topics=TOPICS[:2]).play()  # fmt: skip
        assert s.wait_for(lambda: len(cams) > 5, timeout=20)
    assert node.base is None and node.n_maps >= 1
    assert poses == [] and {c.header.frame_id for c in cams} == {node.marker_map.frame_id}
