"""Benchmark of lego_slam.aruco (run with ``./kit bench -k aruco`` or
``pytest -s -p no:nbval -o addopts="" tests/benchmarks/bench_aruco.py``).

Detection + pose of every marker in 640x480 frames rendered by the simulator
(the room seen from its centre while the robot turns on the spot, 3-7 markers
per frame), timed for:

* the kit: ``MarkerDetector`` (edge-line corner refinement in linear light)
  + ``estimate_poses`` (IPPE_SQUARE, solutions polished by Gauss-Newton, ambiguity
  test, covariance);
* the kit with ``refinement="edges"`` (a homography fitted to every
  black/white edge of each decoded marker, in undistorted coordinates);
* the plain OpenCV recipe a tutorial gives: ``ArucoDetector`` with
  ``CORNER_REFINE_SUBPIX`` + one ``cv2.solvePnP(..., SOLVEPNP_IPPE_SQUARE)``
  per marker.

Goal: the kit (both refinements) at >= 60 frames/s on this machine.  The machine's 2 cores are
shared by several people, so wall-clock rates swing by 3-4x with their load;
the goal is asserted on the CPU time of one core (``cv2.setNumThreads(1)``,
``time.process_time``), which other processes do not inflate.  Wall-clock
figures are printed too.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from lego_slam.aruco import MarkerDetector, estimate_poses, marker_object_points
from lego_slam.camera import CameraModel
from lego_slam.core import data
from lego_slam.core.geometry import make_transform
from lego_slam.sim.camera import CameraParams, render_frame
from lego_slam.sim.world import load_world


def _frames(n=12):
    world = load_world(data.path("worlds/room.yaml"))
    params = CameraParams()
    rng = np.random.default_rng(0)
    R_link_opt = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])  # optical axes in a z-up, x-forward frame
    frames = []
    for k in range(n):
        yaw = 2 * np.pi * k / n
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ R_link_opt
        frames.append(render_frame(world, make_transform(R, [2.4, 1.8, 0.25]), params, rng))
    return frames, CameraModel.from_camera_info(params.to_camera_info()), world.markers[0].size


def _time(fn, frames, repeat=7, clock=time.process_time):
    best = float("inf")
    for _ in range(repeat):
        t = clock()
        for f in frames:
            fn(f)
        best = min(best, (clock() - t) / len(frames))
    return best


def test_bench_detection_and_pose():
    frames, cam, size = _frames()
    det = MarkerDetector("DICT_4X4_100")

    def kit(img):
        return estimate_poses(det.detect(img), size, cam)

    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    raw = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_100), params)
    obj = marker_object_points(size)

    def plain(img):
        corners, ids, _ = raw.detectMarkers(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
        return [
            cv2.solvePnP(obj, c.reshape(4, 2), cam.K, cam.D, flags=cv2.SOLVEPNP_IPPE_SQUARE) for c in corners
        ]

    det_edges = MarkerDetector("DICT_4X4_100", refinement="edges", camera=cam)

    def kit_edges(img):
        return estimate_poses(det_edges.detect(img), size, cam)

    n_markers = [len(kit(f)) for f in frames]
    assert [len(kit_edges(f)) for f in frames] == n_markers
    assert min(n_markers) >= 2 and sum(n_markers) == sum(len(plain(f)) for f in frames)
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        t_kit = _time(kit, frames)
        t_edges = _time(kit_edges, frames)
        t_plain = _time(plain, frames)
        t_detect = _time(lambda f: det.detect(f), frames)
        detections = [det.detect(f) for f in frames]
        t_pose = _time(lambda d: estimate_poses(d, size, cam), detections)
    finally:
        cv2.setNumThreads(threads)
    wall_kit = _time(kit, frames, clock=time.perf_counter)
    wall_plain = _time(plain, frames, clock=time.perf_counter)
    print(
        f"\naruco 640x480, {np.mean(n_markers):.1f} markers/frame, CPU time of one core: "
        f"kit {1 / t_kit:.0f} frames/s ({1e3 * t_kit:.2f} ms; detection {1e3 * t_detect:.2f} ms, "
        f"poses {1e3 * t_pose:.2f} ms), edges {1 / t_edges:.0f} frames/s ({1e3 * t_edges:.2f} ms), plain OpenCV subpix + solvePnP {1 / t_plain:.0f} frames/s "
        f"({1e3 * t_plain:.2f} ms), kit/plain {t_kit / t_plain:.2f}; wall clock ({cv2.getNumThreads()} threads, "
        f"shared machine): kit {1 / wall_kit:.0f} frames/s, plain {1 / wall_plain:.0f} frames/s"
    )
    assert 1 / t_kit >= 60.0 and 1 / t_edges >= 60.0
    assert t_kit / t_plain < 3.0  # the edge-line refinement and the pose polish cost at most 3x plain OpenCV
