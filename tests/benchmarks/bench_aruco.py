"""Benchmark of lego_slam.aruco (run with ``./kit bench -k aruco`` or
``pytest -s -p no:nbval -o addopts="" tests/benchmarks/bench_aruco.py``).

Detection + pose of every marker in 640x480 frames rendered by the simulator
(the room seen from its centre while the robot turns on the spot, 3-7 markers
per frame), timed for:

* the kit: ``MarkerDetector`` (edge-line corner refinement in linear light)
  + ``estimate_poses`` (IPPE_SQUARE, both solutions polished by LM, ambiguity
  test, covariance);
* the plain OpenCV recipe a tutorial gives: ``ArucoDetector`` with
  ``CORNER_REFINE_SUBPIX`` + one ``cv2.solvePnP(..., SOLVEPNP_IPPE_SQUARE)``
  per marker.

Goal: the kit at >= 60 frames/s on this machine (2 shared cores).
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from lego_slam import data
from lego_slam.aruco import MarkerDetector, estimate_poses, marker_object_points
from lego_slam.camera import CameraModel
from lego_slam.geometry import make_transform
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


def _time(fn, frames, repeat=7):
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        for f in frames:
            fn(f)
        best = min(best, (time.perf_counter() - t) / len(frames))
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

    n_markers = [len(kit(f)) for f in frames]
    assert min(n_markers) >= 2 and sum(n_markers) == sum(len(plain(f)) for f in frames)
    t_kit = _time(kit, frames)
    t_plain = _time(plain, frames)
    t_detect = _time(lambda f: det.detect(f), frames)
    print(
        f"\naruco 640x480, {np.mean(n_markers):.1f} markers/frame: kit {1 / t_kit:.0f} frames/s "
        f"({1e3 * t_kit:.2f} ms: detection {1e3 * t_detect:.2f} ms, poses {1e3 * (t_kit - t_detect):.2f} ms); "
        f"plain OpenCV subpix+solvePnP {1 / t_plain:.0f} frames/s ({1e3 * t_plain:.2f} ms); "
        f"kit/plain time ratio {t_kit / t_plain:.2f}"
    )
    assert 1 / t_kit >= 60.0
