"""The live aruco_slam node on real rclpy over loopback: room_spin played into it gives the offline marker map."""

from __future__ import annotations

import numpy as np
import pytest
from ros2_support import own_process, require_ros

require_ros()


from geometry_msgs.msg import PoseStamped  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from lego_slam.core import data  # noqa: E402
from lego_slam.core.geometry import transform_from_pos_quat  # noqa: E402
from lego_slam.io import open_recording  # noqa: E402
from lego_slam.marker_slam import build_marker_map, map_error, observe_recording, true_map  # noqa: E402
from lego_slam.ros2.aruco_node import ArucoSlamNode  # noqa: E402
from lego_slam.ros2.bag_player import BagPlayer  # noqa: E402
from lego_slam.ros2.harness import LiveSession  # noqa: E402
from lego_slam.ros2.qos import qos_profile  # noqa: E402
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
    # ... hence the offline (lego-slam markers) map, published as a MarkerArray in the first marker's frame
    ref = build_marker_map(obs).map
    live = _markers(arrays[-1])
    assert sorted(live) == sorted(int(i) for i in ref.ids) and len(live) == 48
    for i, T in ref.as_dict().items():
        np.testing.assert_allclose(live[i], T, atol=1e-9)
    err = map_error(ref, true_map(load_world(data.path("worlds/room.yaml"))))
    assert err.position_rmse < 0.02
    # robot poses published while mapping (against the map of that moment, in its frame) follow the truth
    assert len(poses) > 30 and {p.header.frame_id for p in poses} == {"aruco_map"}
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
