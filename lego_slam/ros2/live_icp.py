"""Lidar odometry one scan at a time: the offline :func:`lego_slam.icp.odometry.lidar_odometry`, incrementally.

The offline lidar odometry runs over a whole :class:`~lego_slam.io.types.ScanStream`
in one call.  A live node receives one ``LaserScan`` at a time, so
:class:`LiveLidarOdometry` keeps the loop's state (previous pose, velocity,
keyframe pose, local map) between calls and performs *the same* steps in the
same order with the same library functions (``ranges_to_points``,
``voxel_downsample``, ``to_base``, ``icp`` against the same local map), so
that feeding it the scans of a recording one by one gives the offline
trajectory to the last bit.  :class:`OdomBuffer` is the live counterpart of
:func:`~lego_slam.icp.odometry.odom_at`: it interpolates wheel odometry at a
scan time exactly as the offline function does (unwrapped yaw, held at the
ends), using only the messages received so far.

No ROS import here: this module is plain numpy and is tested offline.

Examples
--------
>>> import numpy as np
>>> buf = OdomBuffer()
>>> buf.add(0.0, [0.0, 0.0, 3.1]), buf.add(1.0, [1.0, 0.0, -3.1])
(True, True)
>>> bool(buf.covers(0.5)), bool(buf.covers(1.5))
(True, False)
>>> x, y, yaw = buf.at(0.5)   # across ±pi the yaw is interpolated the short way
>>> float(x), round(abs(float(yaw)), 4)
(0.5, 3.1416)
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .. import geometry as geo
from ..errors import RegistrationError
from ..icp.core import ICPTarget, icp
from ..icp.odometry import OdometryConfig, _LocalMap, odom_at
from ..io.types import OdometryStream
from ..scan import mount_pose, ranges_to_points, to_base, voxel_downsample

__all__ = ["OdomBuffer", "LiveLidarOdometry", "StepResult"]


class OdomBuffer:
    """Wheel-odometry samples received so far, interpolated like :func:`odom_at`.

    Samples must arrive in time order (older ones are refused by :meth:`add`).
    The buffer keeps at most ``max_samples``; when it is full the oldest half
    is dropped (that changes the unwrapped yaw only by multiples of 2π, so
    interpolated poses change by rounding only).
    """

    def __init__(self, max_samples: int = 200_000) -> None:
        self.max_samples = int(max_samples)
        self._t: list[float] = []
        self._p: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self._t)

    @property
    def last_stamp(self) -> float:
        """Stamp of the newest sample (``-inf`` when empty), seconds."""
        return self._t[-1] if self._t else -np.inf

    def add(self, stamp: float, pose: ArrayLike) -> bool:
        """Append ``pose = [x, y, yaw]`` at ``stamp``; False (ignored) if not newer than the last one."""
        if self._t and not stamp > self._t[-1]:
            return False
        self._t.append(float(stamp))
        self._p.append(np.asarray(pose, dtype=float).reshape(3))
        if len(self._t) > self.max_samples:
            half = len(self._t) // 2
            del self._t[:half], self._p[:half]
        return True

    def covers(self, stamp: float) -> bool:
        """True when a sample at or after ``stamp`` was received (interpolation needs nothing newer)."""
        return bool(self._t) and self._t[-1] >= stamp

    def at(self, stamp: float) -> np.ndarray:
        """Pose ``(3,)`` at ``stamp`` (held at the ends), as :func:`odom_at` on the samples so far."""
        stream = OdometryStream(
            np.asarray(self._t), np.asarray(self._p).reshape(-1, 3), np.zeros((len(self), 3))
        )
        return odom_at(stream, np.array([stamp]))[0]


@dataclass
class StepResult:
    """Outcome of one :meth:`LiveLidarOdometry.step`.

    Attributes
    ----------
    pose : (3,) float — ``[x, y, yaw]`` of ``base_link`` in the odometry frame
    rmse : float — registration RMSE, metres (NaN for the first scan and fallbacks)
    iterations : int
    fallback : bool — the registration failed and the prediction was taken
    reason : str — why (empty otherwise)
    keyframe : bool — the scan became a keyframe of the local map
    seconds : float — wall-clock processing time of the step
    """

    pose: np.ndarray
    rmse: float
    iterations: int
    fallback: bool
    reason: str
    keyframe: bool
    seconds: float


class LiveLidarOdometry:
    """Incremental lidar odometry with the state of the offline loop.

    Parameters
    ----------
    config : OdometryConfig, optional
        Same parameters as offline (``lego-slam icp`` defaults).
    mount : pose (3,) or 4×4, optional
        ``T_base_laser``; identity when omitted.

    Notes
    -----
    The prior of scan ``k`` is the wheel-odometry increment when
    ``odom_pose`` is given for both scan ``k-1`` and scan ``k`` (and
    ``config.prior`` is ``auto`` or ``odom``), otherwise the constant-velocity
    prediction (or none, for ``prior="none"``).  The offline function decides
    once per recording; when odometry is present throughout, both agree.
    """

    def __init__(self, config: OdometryConfig | None = None, mount: ArrayLike | None = None) -> None:
        self.config = config or OdometryConfig()
        self.mount = mount_pose(mount)
        self.n_scans = 0
        self.n_keyframes = 0
        self.n_fallbacks = 0
        self.pose: np.ndarray | None = None
        self._prev_odom: np.ndarray | None = None
        self._velocity = np.zeros(3)
        self._prev_pts: np.ndarray | None = None
        self._prev_target: ICPTarget | None = None
        cfg = self.config
        self._local = _LocalMap(cfg.submap_keyframes, cfg.map_voxel, cfg.submap_radius)
        self._key_pose: np.ndarray | None = None
        self._info = None  # Gaussian prior information of each registration (prior_sigma), as offline
        if min(cfg.prior_sigma) > 0 and cfg.icp.method == "p2l":
            sxy, syaw = cfg.prior_sigma
            self._info = cfg.scan_sigma**2 * np.diag([1 / sxy**2, 1 / sxy**2, 1 / syaw**2])

    def _points(
        self, ranges: np.ndarray, angles: np.ndarray, range_min: float, range_max: float
    ) -> np.ndarray:
        cfg = self.config
        pts = ranges_to_points(ranges, angles, range_min, min(range_max, cfg.max_range))
        if cfg.stride > 1:
            pts = pts[:: cfg.stride]
        if cfg.voxel > 0:
            pts = voxel_downsample(pts, cfg.voxel)
        return to_base(pts, self.mount)

    def step(
        self,
        ranges: ArrayLike,
        angles: ArrayLike,
        range_min: float,
        range_max: float,
        odom_pose: ArrayLike | None = None,
    ) -> StepResult:
        """Register one scan and return the new pose.

        Parameters
        ----------
        ranges : (B,) float32, metres, as recorded
        angles : (B,) float, radians, laser frame
        range_min, range_max : float, metres
        odom_pose : (3,) float, optional
            Wheel-odometry pose of ``base_link`` at this scan's time.
        """
        t0 = time.perf_counter()
        cfg = self.config
        use_odom_prior = cfg.prior in ("auto", "odom")
        odom = (
            None if odom_pose is None or not use_odom_prior else np.asarray(odom_pose, dtype=float).reshape(3)
        )
        pts = self._points(np.asarray(ranges), np.asarray(angles, dtype=float), range_min, range_max)
        self.n_scans += 1
        if self.pose is None:  # the first scan starts the trajectory and the map
            self.pose = odom.copy() if odom is not None else np.zeros(3)
            self._prev_odom = odom
            self._prev_pts = pts
            if cfg.mode == "scan2scan":
                self._prev_target = ICPTarget(pts, ordered=True)
            else:
                self._local.add(geo.transform_points(self.pose, pts), self.pose)
            self._key_pose = self.pose.copy()
            self.n_keyframes = 1
            return StepResult(self.pose.copy(), np.nan, 0, False, "", True, time.perf_counter() - t0)

        prev = self.pose
        if odom is not None and self._prev_odom is not None:
            delta = geo.relative(self._prev_odom, odom)
        elif cfg.prior == "none":
            delta = np.zeros(3)
        else:
            delta = self._velocity
        guess = geo.compose(prev, delta)
        # a second start from the constant-velocity prediction when it disagrees with the wheels
        starts = [delta]
        if odom is not None and self._prev_odom is not None and cfg.multi_start:
            gap = geo.relative(delta, self._velocity)
            if np.hypot(gap[0], gap[1]) > 0.02 or abs(gap[2]) > np.radians(1.0):
                starts.append(self._velocity)
        info = self._info
        rmse, iters, fallback, reason = np.nan, 0, False, ""
        try:
            if cfg.mode == "scan2scan" and (
                self._prev_target is None or len(self._prev_target) < cfg.icp.min_points
            ):
                raise RegistrationError(f"previous scan has {len(self._prev_pts)} usable points")
            best = None
            for d0 in starts:
                if cfg.mode == "scan2scan":
                    pri = None if info is None else (delta, info)
                    r = icp(pts, self._prev_target, d0, cfg.icp, prior=pri)
                    e = geo.compose(prev, r.pose)
                else:
                    pri = None if info is None else (guess, info)
                    r = icp(pts, self._local.target, geo.compose(prev, d0), cfg.icp, prior=pri)
                    e = r.pose
                # more inliers wins; the RMSE breaks ties
                if best is None or (r.n_inliers, -r.rmse) > (best[0].n_inliers, -best[0].rmse):
                    best = (r, e)
            res, est = best
            if (res.degenerate and info is None) or (not res.converged and res.reason and not res.degenerate):
                raise RegistrationError(res.reason or "did not converge")
            if np.hypot(*(est[:2] - guess[:2])) > cfg.max_correction:
                raise RegistrationError(
                    f"correction {np.hypot(*(est[:2] - guess[:2])):.2f} m exceeds {cfg.max_correction} m"
                )
            pose = est
            rmse, iters = float(res.rmse), int(res.iterations)
        except RegistrationError as exc:
            pose, fallback, reason = guess, True, str(exc)
            self.n_fallbacks += 1
        self._velocity = geo.relative(prev, pose)
        self.pose = np.asarray(pose, dtype=float)
        self._prev_odom = odom
        keyframe = False
        if cfg.mode == "scan2scan":
            self._prev_pts = pts
            self._prev_target = ICPTarget(pts, ordered=True) if len(pts) >= 3 else None
        else:
            moved = geo.relative(self._key_pose, self.pose)
            if np.hypot(moved[0], moved[1]) >= cfg.keyframe_distance or abs(moved[2]) >= cfg.keyframe_angle:
                if len(pts) >= 3:
                    self._local.add(geo.transform_points(self.pose, pts), self.pose)
                    self._key_pose = self.pose.copy()
                    self.n_keyframes += 1
                    keyframe = True
        return StepResult(self.pose.copy(), rmse, iters, fallback, reason, keyframe, time.perf_counter() - t0)
