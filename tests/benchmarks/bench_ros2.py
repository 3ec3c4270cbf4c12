"""The live icp_odometry node against the 10 Hz scan period, and against the offline lidar odometry.

Run with ``./kit bench`` (with the ROS extra: ``LEGO_SLAM_ROS=1 ./kit bench``) or
``pytest -s -p no:nbval -o addopts="" tests/benchmarks/bench_ros2.py``.

The first 30 s of the bundled ``room_loop`` are played in real time
(``rate 1``) with the drivers' QoS (sensor-data, best effort, for ``/scan``;
reliable ``/odom``) into the node, on a private loopback domain, with the
player, the node and a subscriber in one process (what a student's laptop
does with ``lego-slam ros play`` and ``lego-slam ros icp``).  Measured:

* processing time per scan (the node's ICP step: points, voxel filter,
  registration against the local map, keyframe update), as the median, 95th
  percentile and maximum, and the headroom = scan period (100 ms) / p95;
* latency per scan: from the scan's callback to its ``/odom_icp`` being
  published, which includes waiting for the ``/odom`` message after the scan
  (the prior interpolates between the two around it; ``/odom`` is 30 Hz);
* scans lost: received but not published, and published against recorded,
  and the node's own counters (``n_dropped``: its queue overflowed;
  ``n_lost``: gaps in the publisher's sequence numbers);
* the same scans through the offline ``lidar_odometry`` in the same run:
  the per-scan cost of running live (executor, messages, conversions).
"""

from __future__ import annotations

import numpy as np
import pytest

from lego_slam.ros2.runtime import rclpy_available

pytestmark = pytest.mark.skipif(
    not rclpy_available(), reason="rclpy not importable (LEGO_SLAM_ROS=1 ./kit bench)"
)

SECONDS = 30.0
PERIOD = 0.1


def test_live_icp_keeps_up_with_10hz():
    from nav_msgs.msg import Odometry

    from lego_slam.core import data
    from lego_slam.icp.odometry import lidar_odometry, odom_at
    from lego_slam.io import open_recording
    from lego_slam.io.types import ScanStream
    from lego_slam.ros2.bag_player import BagPlayer
    from lego_slam.ros2.harness import LiveSession
    from lego_slam.ros2.icp_node import IcpOdometryNode
    from lego_slam.ros2.qos import qos_profile

    bag = data.path("bags/room_loop")
    rec = open_recording(bag)
    s = rec.scan()
    n = int(np.sum(s.stamps < rec.start + SECONDS))
    sub = ScanStream(s.stamps[:n], s.ranges[:n], s.angles, s.range_min, s.range_max, s.frame_id)
    off = lidar_odometry(
        sub, odom_poses=odom_at(rec.odom(), sub.stamps), mount=rec.tf.lookup("base_link", "laser")
    )
    offline_per_scan = off.elapsed / n

    with LiveSession() as ses:
        node = ses.node(IcpOdometryNode)  # the defaults: sensor-data QoS on /scan
        got = ses.collect("/odom_icp", Odometry, qos=qos_profile("reliable", 100))
        played = ses.node(BagPlayer, spin=False, bag=str(bag), rate=1.0, duration=SECONDS, wait_for_subscribers=1,
                          topics=["/scan", "/odom", "/tf_static"]).play()["/scan"]  # fmt: skip
        ses.wait_for(lambda: len(got) >= node.n_scans_received, timeout=5)
        step = np.array(node.step_seconds)
        lat = np.array(node.latency_seconds)
        received, dropped, lost, first = node.n_scans_received, node.n_dropped, node.n_lost, node.first_seq
    p50, p95, pmax = np.percentile(step, 50), np.percentile(step, 95), step.max()
    print(f"\nlive icp_odometry on {SECONDS:.0f} s of room_loop at rate 1 ({n} scans recorded):")
    print(f"  played {played}, received {received}, published {len(got)}, missing {n - len(got)} "
          f"(node counters: {dropped} dropped from its queue, {lost} lost on the way, first sequence number {first})")  # fmt: skip
    print(
        f"  processing per scan: median {p50 * 1e3:.1f} ms, p95 {p95 * 1e3:.1f} ms, max {pmax * 1e3:.1f} ms"
    )
    print(f"  headroom at 10 Hz: period / p95 = {PERIOD / p95:.1f}x  (period / median = {PERIOD / p50:.1f}x)")
    q = np.percentile(lat, [50, 95, 99]) * 1e3
    print(f"  latency scan -> /odom_icp: median {q[0]:.1f} ms, p95 {q[1]:.1f} ms, p99 {q[2]:.1f} ms")
    print(f"  offline lidar_odometry on the same scans: {offline_per_scan * 1e3:.1f} ms per scan; "
          f"live mean / offline mean = {step.mean() / offline_per_scan:.2f}")  # fmt: skip
    assert received == n and len(got) == n  # nothing lost at 10 Hz with best-effort /scan
    assert dropped == 0 and lost == 0  # and the node's own counters agree
    assert PERIOD / p95 >= 3.0  # keeps up with headroom: the 95th percentile under a third of the period
    assert np.percentile(lat, 95) < PERIOD  # a pose comes out before the next scan arrives
