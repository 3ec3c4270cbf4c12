"""Every method of the kit on one recording, against its ground truth: one table, data for plots.

:func:`compare_methods` runs, on a recording with ``/ground_truth`` (the kit's
simulated bags):

* **wheel odometry** — encoder ticks with the nominal robot parameters
  (:func:`lego_slam.odometry.odometry_from_joints`);
* **gyro-fused odometry** — the same wheels with the EV3 gyro's heading
  (:func:`lego_slam.odometry.gyro.fuse_heading`);
* **ICP odometry** — scan-to-map lidar odometry (:mod:`lego_slam.icp.odometry`);
* **pose-graph SLAM** — keyframes, odometry edges and lidar loop closures
  (:func:`lego_slam.slam.pipeline.run_slam`; its front end is the gyro-fused
  odometry on the kit's bags);
* **ArUco localisation** — each camera frame located against the surveyed marker
  map of the world (:func:`lego_slam.marker_slam.localize`), all frames then
  smoothed together (:func:`lego_slam.marker_slam.smooth_localization`), kept planar
  (``x, y, yaw`` of ``base_link``: the robot drives on the floor);

and, for the map column, the **ground-truth poses** themselves.

Each trajectory is scored by :func:`lego_slam.evaluation.compare` (ATE after an
SE(3) fit, RPE over 1 m, drift after aligning the first poses).  Map quality:
the scans integrated at the trajectory's poses — moved into the world by the
ATE fit, so a map is judged on its shape, not on where it starts — scored
against the world's true map (:func:`lego_slam.grid.score_map`: occupied
precision and recall within one cell, free-space IoU).  Time per frame: wall
seconds of the method divided by its input frames (scans, joint messages,
camera images).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..core.errors import RecordingError
from ..core.trajectory import Trajectory
from ..evaluation import compare
from ..grid import GridSpec, MappingConfig, build_map, scan_poses, score_map, visible_truth, world_map
from ..odometry import DiffDriveParams, odometry_from_joints

__all__ = ["MethodRun", "MethodComparison", "compare_methods", "map_score"]

#: row order and names of the table
METHODS = ("wheel odometry", "gyro-fused odometry", "ICP odometry", "pose-graph SLAM", "ArUco localisation")


@dataclass
class MethodRun:
    """One method's output.

    Attributes
    ----------
    name : str
    trajectory : Trajectory — ``base_link`` (in ``odom`` or ``map``)
    seconds : float — wall time of the method
    frames : int — its input frames
    """

    name: str
    trajectory: Trajectory
    seconds: float
    frames: int

    @property
    def ms_per_frame(self) -> float:
        return 1e3 * self.seconds / max(self.frames, 1)


@dataclass
class MethodComparison:
    """What :func:`compare_methods` returns.

    Attributes
    ----------
    runs : dict name → MethodRun
    table : lego_slam.evaluation.Comparison — ATE / RPE / drift rows (same names)
    maps : dict name → (H, W) int8 occupancy in the world frame (incl. ``"ground-truth poses"``)
    scores : dict name → lego_slam.grid.MapScore
    truth_map : (H, W) int8 — the part of the world's true map the lidar could see
    spec : GridSpec — geometry of every map
    aligned : dict name → Trajectory — moved into the world frame by the ATE fit
    reference : Trajectory — the ground truth
    slam : SlamRun — the pose-graph run (loop closures, keyframes)
    """

    runs: dict
    table: object
    maps: dict
    scores: dict
    truth_map: np.ndarray
    spec: object
    aligned: dict
    reference: Trajectory
    slam: object

    def rows(self) -> list[dict]:
        """One dict per method: the evaluation row + map scores + ms per frame."""
        out = []
        for r in self.table.rows:
            row = dict(r)
            s = self.scores.get(r["name"])
            if s is not None:
                row.update(
                    map_precision=s.occupied_precision, map_recall=s.occupied_recall, map_free_iou=s.free_iou
                )
            row["ms_per_frame"] = self.runs[r["name"]].ms_per_frame
            out.append(row)
        s = self.scores.get("ground-truth poses")
        if s is not None:
            out.append(
                {"name": "ground-truth poses", "map_precision": s.occupied_precision,
                 "map_recall": s.occupied_recall, "map_free_iou": s.free_iou}
            )  # fmt: skip
        return out

    def to_markdown(self) -> str:
        """The comparison as one Markdown table (— where a metric does not apply)."""
        cols = [
            ("name", "method", "{}"), ("ate_rmse_m", "ATE RMSE [cm]", "{:.1f}", 100),
            ("ate_rot_rmse_deg", "ATE rot [°]", "{:.2f}"), ("rpe_trans_rmse_m", "RPE 1 m [cm]", "{:.1f}", 100),
            ("rpe_rot_rmse_deg", "RPE rot [°]", "{:.2f}"), ("drift_percent", "drift [% of path]", "{:.2f}"),
            ("map_precision", "map precision", "{:.3f}"), ("map_recall", "map recall", "{:.3f}"),
            ("map_free_iou", "free IoU", "{:.3f}"), ("ms_per_frame", "ms / frame", "{:.2f}"),
        ]  # fmt: skip
        lines = ["| " + " | ".join(c[1] for c in cols) + " |", "|" + "---|" * len(cols)]
        for r in self.rows():
            cells = []
            for c in cols:
                v = r.get(c[0])
                cells.append("—" if v is None else c[2].format(v * (c[3] if len(c) > 3 else 1)))
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)


def map_score(rec, traj: Trajectory, spec, truth, *, model=None, stride: int = 1):
    """Occupancy grid of ``rec``'s scans at ``traj`` (world frame) and its score against ``truth``.

    ``stride``: integrate every ``stride``-th scan only (1: all of them).
    """
    from ..slam.pipeline import laser_mount  # scipy: slow to import

    if stride < 1:
        raise ValueError(f"stride must be a positive number of scans, got {stride}")
    scans = rec.scan()
    start, end = scan_poses(traj, scans, laser_mount(rec, scans))
    config = MappingConfig(spec=spec, model=model)
    every = np.arange(0, len(scans), stride)
    occ = build_map(scans, start, poses_end=end, config=config, indices=every).grid.to_occupancy()
    return occ, score_map(occ, truth)


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def compare_methods(
    rec, world, *, slam_config=None, aruco: bool = True, map_stride: int = 1, progress: bool = False
) -> MethodComparison:
    """Run every method on ``rec`` and score it against ``rec.ground_truth`` and ``world``.

    Parameters
    ----------
    rec : Recording — with ``/ground_truth``, ``/joint_states``, ``/imu``, ``/scan`` (and images for ArUco)
    world : World — the simulated world (true map, surveyed markers)
    slam_config : PipelineConfig, optional
    aruco : bool — include the ArUco localisation (it decodes every image)
    map_stride : int — build every map from every ``map_stride``-th scan (1: all scans; the
        trajectories always use all of them); every method's map is built from the same scans.
    progress : bool — tqdm bars

    Raises
    ------
    RecordingError
        No ground truth (or a missing stream).
    """
    from ..slam.pipeline import laser_mount, run_slam, wheel_gyro_odometry  # scipy: slow to import

    gt = rec.ground_truth
    if gt is None:
        raise RecordingError(f"{rec.path}: the comparison needs a /ground_truth trajectory")
    runs: dict[str, MethodRun] = {}
    joints = rec.joints()
    params = DiffDriveParams()
    wheel, t = _timed(lambda: odometry_from_joints(joints, params, name=METHODS[0]))
    runs[METHODS[0]] = MethodRun(METHODS[0], wheel, t, len(joints))

    fz, t = _timed(lambda: wheel_gyro_odometry(rec, params=params))
    runs[METHODS[1]] = MethodRun(METHODS[1], fz.with_name(METHODS[1]), t, len(joints))
    slam = run_slam(rec, config=slam_config, progress=progress)
    n_scans = len(slam.trajectory)
    if slam.lidar is not None:
        lidar, t = slam.lidar, slam.elapsed["odometry"]
    else:
        from ..icp.odometry import odometry_from_recording  # scipy: slow to import

        lidar, t = _timed(
            lambda: odometry_from_recording(rec, config=slam.config.odometry, progress=progress)
        )
    runs[METHODS[2]] = MethodRun(METHODS[2], lidar.trajectory.with_name(METHODS[2]), t, n_scans)
    runs[METHODS[3]] = MethodRun(METHODS[3], slam.trajectory.with_name(METHODS[3]), slam.wall_time, n_scans)
    if aruco:
        from ..marker_slam import (  # cv2 + scipy: slow to import
            localize,
            observe_recording,
            smooth_localization,
            true_map,
        )

        surveyed = true_map(world)

        def visual():
            obs = observe_recording(rec, surveyed.size, surveyed.dictionary, progress=progress)
            # per-frame PnP over all visible markers, then every frame smoothed together
            located = smooth_localization(obs, surveyed, localize(obs, surveyed)).base_trajectory(METHODS[4])
            # a planar robot: keep x, y, yaw (the camera's height and tilt errors are not the robot's)
            return obs, Trajectory.from_se2(
                located.stamps, located.se2, frame_id=surveyed.frame_id, name=METHODS[4]
            )  # the surveyed map's frame: the world's, named marker_map

        (obs, vis), t = _timed(visual)
        runs[METHODS[4]] = MethodRun(METHODS[4], vis, t, obs.n_frames)
    table = compare([r.trajectory for r in runs.values()], reference=gt)
    aligned = {name: res["ate"].alignment.apply(runs[name].trajectory) for name, res in table.results.items()}
    # maps: one grid over the world, the truth the lidar could see from the true poses
    spec = GridSpec.covering(np.array(world.bounds()).reshape(-1, 2), 0.05, margin=0.5)
    scans = rec.scan()
    gt_start, _ = scan_poses(gt, scans, laser_mount(rec, scans))
    ok = np.isfinite(gt_start).all(axis=1)
    truth = visible_truth(world_map(world, spec), spec, gt_start[ok][::5], scans.range_max)
    maps, scores = {}, {}
    for name, traj in [*aligned.items(), ("ground-truth poses", gt)]:
        maps[name], scores[name] = map_score(rec, traj, spec, truth, stride=map_stride)
    return MethodComparison(runs, table, maps, scores, truth, spec, aligned, gt, slam)
