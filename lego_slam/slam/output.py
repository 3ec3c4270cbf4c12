"""Write a SLAM run as a ROS 2 bag that plays in RViz2 and opens in Foxglove.

The bag (mcap storage) holds

* ``/map`` — ``nav_msgs/OccupancyGrid``, one message stamped at the first scan,
  recorded with transient-local (latched) QoS like ``map_server``'s, so a
  viewer that joins late still gets it;
* ``/tf`` — ``map → odom`` (the SLAM correction) and ``odom → base_link``
  (the lidar odometry) at every scan; ``/tf_static`` — ``base_link → laser``;
* ``/path`` — ``nav_msgs/Path`` of the (final, optimised) keyframes up to the current scan, every ``path_every`` scans,
  and the full trajectory at the last scan;
* the scans as recorded (``sensor_msgs/LaserScan``, frame ``laser``).

The :class:`lego_slam.io.writer.BagWriter` latches the topics in :data:`LATCHED`.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..core.geometry import transform_from_se2
from ..io.writer import BagWriter

__all__ = ["LATCHED", "write_slam_bag"]

#: topics recorded with transient-local QoS
LATCHED = frozenset({"/tf_static", "/map"})


def write_slam_bag(
    path: str | os.PathLike[str],
    rec,
    run,
    occupancy: np.ndarray,
    spec,
    *,
    topic: str | None = None,
    scan_topic: str = "/scan",
    path_every: int = 50,
    progress: bool = False,
) -> Path:
    """Write the bag folder ``path`` (atomically); returns it.

    Parameters
    ----------
    path : path — bag folder; its mcap file is ``<path>/<name>.mcap``
    rec : Recording — the scans are taken from it
    run : lego_slam.slam.pipeline.SlamRun
    occupancy : (H, W) int8 — the map, −1 / 0..100
    spec : GridSpec — its geometry (frame ``map``)
    topic : str, optional — scan stream of ``rec``
    scan_topic : str — topic of the scans in the bag
    path_every : int — scans between ``/path`` messages
    progress : bool — tqdm bar over the scans
    """
    from .pipeline import laser_mount  # the pipeline loads scipy (ICP, pose graph)

    scans = run.scans(rec, topic)
    traj = run.trajectory
    n = len(traj)
    stamps = traj.stamps
    mount = laser_mount(rec, scans, run.config.base_frame)
    T_base_laser = np.eye(4) if mount is None else np.asarray(mount, dtype=float)
    laser = (scans.frame_id or "laser").lstrip("/") or "laser"  # ROS 1 bags say "/laser"; tf2 refuses it
    m2o = run.map_to_odom()
    odo = run.odometry.se2
    keys = run.slam.keyframes
    steps = range(n)
    if progress:
        from tqdm.auto import tqdm  # tqdm: slow to import, progress bars only

        steps = tqdm(steps, desc="bag", unit="scan")
    with BagWriter(path, latched_topics=LATCHED) as w:
        w.tf(float(stamps[0]), [("base_link", laser, T_base_laser)], static=True)
        w.occupancy_grid(
            "/map", float(stamps[0]), occupancy, resolution=spec.resolution, origin_xyyaw=spec.origin,
            frame_id="map",
        )  # fmt: skip
        for i in steps:
            t = float(stamps[i])
            w.tf(
                t,
                [
                    ("map", "odom", transform_from_se2(m2o[i])),
                    ("odom", "base_link", transform_from_se2(odo[i])),
                ],
            )
            w.scan(
                scan_topic, t, scans.ranges[i], angle_min=float(scans.angles[0]),
                angle_increment=float(scans.angles[1] - scans.angles[0]) if len(scans.angles) > 1 else 0.0,
                range_min=float(scans.range_min), range_max=float(scans.range_max), frame_id=laser,
                time_increment=float(scans.time_increment), scan_time=float(scans.scan_time),
            )  # fmt: skip
            if i == n - 1:
                w.path("/path", t, traj, frame_id="map")
            elif path_every and i % path_every == 0 and i > 0:
                w.path("/path", t, traj.subset(keys[keys <= i]), frame_id="map")
    return Path(path)
