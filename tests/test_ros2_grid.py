"""The live grid_mapper node on real rclpy over loopback: /map equals and scores like the offline map."""

from __future__ import annotations

import time

import numpy as np
import pytest
from ros2_support import own_process, require_ros

require_ros()


from nav_msgs.msg import OccupancyGrid  # noqa: E402

from lego_slam.core import data  # noqa: E402
from lego_slam.grid import (  # noqa: E402
    GridSpec,
    MappingConfig,
    SensorModel,
    build_map,
    scan_poses,
    score_map,
    visible_truth,
    world_map,
)
from lego_slam.io import open_recording  # noqa: E402
from lego_slam.io.types import ScanStream  # noqa: E402
from lego_slam.ros2.bag_player import BagPlayer  # noqa: E402
from lego_slam.ros2.convert import occupancy_from_msg, stamp_to_sec  # noqa: E402
from lego_slam.ros2.grid_node import GridMapperNode  # noqa: E402
from lego_slam.ros2.harness import LiveSession  # noqa: E402
from lego_slam.ros2.qos import qos_profile  # noqa: E402
from lego_slam.sim.world import load_world  # noqa: E402

#: whole recordings or live ROS 2 processes: left out of ./kit test --quick
pytestmark = pytest.mark.slow

BAG = data.path("bags/room_loop")
SECONDS = 12.0


@pytest.fixture(scope="module")
def offline():
    """``lego-slam map --poses ground-truth`` on the first 12 s of room_loop (same grid, model, de-skew)."""
    rec = open_recording(BAG)
    s = rec.scan()
    n = int(np.sum(s.stamps < rec.start + SECONDS))
    sub = ScanStream(s.stamps[:n], s.ranges[:n], s.angles, s.range_min, s.range_max, s.frame_id,
                     time_increment=s.time_increment)  # fmt: skip
    start, end = scan_poses(rec.ground_truth, sub, rec.tf.lookup("base_link", s.frame_id))
    spec = GridSpec.centred((20.0, 20.0), 0.05, frame_id="map")
    res = build_map(sub, start, poses_end=end, config=MappingConfig(spec=spec, model=SensorModel()))
    truth = visible_truth(world_map(load_world(data.path("worlds/room.yaml")), spec), spec, start[::5],
                          SensorModel().max_range)  # fmt: skip
    return {"occ": res.occupancy, "n": n, "last": float(sub.stamps[res.integrated][-1]), "truth": truth}


@own_process()
def test_map_equals_offline_and_scores_the_same(offline):
    with LiveSession() as s:
        # pose_wait: a reliable DDS topic stalls for up to a second when a sample is resent
        node = s.node(GridMapperNode, pose_topic="/ground_truth", pose_type="pose", scan_qos="reliable",
                      qos_depth=2000, publish_rate=5.0, pose_wait=5.0)  # fmt: skip
        maps = s.collect("/map", OccupancyGrid, qos=qos_profile("latched"))
        player = s.node(BagPlayer, spin=False, bag=str(BAG), rate=6.0, duration=SECONDS, reliable=True,
                        wait_for_subscribers=1, topics=["/scan", "/ground_truth", "/tf_static"])  # fmt: skip
        player.play()
        last = offline["last"]
        assert s.wait_for(lambda: maps and stamp_to_sec(maps[-1].header.stamp) == last, timeout=30)
        assert node.mapper.n_integrated == offline["n"], node.mapper.skipped
        assert (node.n_scans_received, node.n_dropped, node.n_lost) == (offline["n"], 0, 0)
    msg = maps[-1]
    occ, res, origin = occupancy_from_msg(msg)
    assert msg.header.frame_id == "map" and occ.shape == (400, 400) and res == pytest.approx(0.05)
    np.testing.assert_allclose(origin, [-10.0, -10.0, 0.0])
    assert set(np.unique(occ)) <= {-1, 0, 100}
    np.testing.assert_array_equal(occ, offline["occ"])
    live, ref = score_map(occ, offline["truth"]), score_map(offline["occ"], offline["truth"])
    assert live.as_dict() == ref.as_dict()
    assert live.occupied_precision > 0.9 and live.free_iou > 0.5  # a real map of the room, not an empty grid


@own_process()
def test_nothing_lost_on_the_bundled_replay():
    """30 s of room_loop at 3x with the node's default queues: every scan arrives and is integrated.

    The callbacks only queue, so the subscriber's DDS queue of ``qos_depth`` = 10 never overflows
    (``n_lost``: no gap in the publisher's sequence numbers) and the node's queue of ``queue_size``
    = 100 scans keeps up (``n_dropped``), while the map is integrated in the node's thread.
    """
    with LiveSession() as s:
        node = s.node(GridMapperNode, pose_topic="/ground_truth", pose_type="pose", scan_qos="reliable",
                      pose_wait=5.0)  # fmt: skip
        counts = s.node(BagPlayer, spin=False, bag=str(BAG), rate=3.0, duration=30.0, reliable=True,
                        wait_for_subscribers=1, topics=["/scan", "/ground_truth", "/tf_static"]).play()  # fmt: skip
        n = counts["/scan"]
        assert n >= 290 and s.wait_for(lambda: node.mapper.n_integrated == n, timeout=20), node.mapper.skipped
        assert (node.n_scans_received, node.n_dropped, node.n_lost) == (n, 0, 0)
        assert node.queue.first_seq is not None  # sequence numbers were seen, so gaps would have counted
        assert node.mapper.skipped == {} and len(node.step_seconds) == n


@own_process()
def test_pose_source_that_never_appears():
    """No pose topic at all: the node waits and logs, keeps publishing the (unknown) latched grid."""
    with LiveSession() as s:
        node = s.node(GridMapperNode, pose_topic="/nobody_publishes_this", frame_id="map", publish_rate=10.0,
                      warn_period=0.3, scan_qos="reliable", qos_depth=500)  # fmt: skip
        maps = s.collect("/map", OccupancyGrid, qos=qos_profile("latched"))
        s.node(BagPlayer, spin=False, bag=str(BAG), rate=10.0, duration=2.0, reliable=True,
               wait_for_subscribers=1, topics=["/scan", "/tf_static"]).play()  # fmt: skip
        time.sleep(1.0)
        assert s.wait_for(lambda: len(maps) >= 1, timeout=5)
        # each scan waited pose_wait for a pose, then was counted as skipped: nothing invented
        assert node.mapper.n_integrated == 0 and node.mapper.skipped == {"no pose": 20}
    occ, _, _ = occupancy_from_msg(maps[-1])
    assert (occ == -1).all()


@own_process()
def test_a_full_queue_drops_the_oldest_scans_and_counts_them():
    """Scans held (waiting for a mount that never comes) beyond ``queue_size``: the oldest go, counted."""
    with LiveSession() as s:
        node = s.node(GridMapperNode, pose_topic="/ground_truth", pose_type="pose", scan_qos="reliable",
                      qos_depth=200, queue_size=5, mount_wait=3.0, warn_period=0.2)  # fmt: skip
        counts = s.node(BagPlayer, spin=False, bag=str(BAG), rate=10.0, duration=2.0, reliable=True,
                        wait_for_subscribers=1, topics=["/scan", "/ground_truth"]).play()  # fmt: skip
        m = counts["/scan"]  # played in 0.2 s, well within mount_wait
        assert m >= 15 and s.wait_for(lambda: node.n_scans_received == m, timeout=5)
        assert s.wait_for(lambda: node.mapper.n_integrated == 5, timeout=10)
        assert (node.n_dropped, node.n_lost, node.mapper.skipped) == (m - 5, 0, {})
    # the five newest scans were integrated: the last one is the map's stamp
    assert node.mapper.last_stamp == open_recording(BAG).scan().stamps[m - 1]
