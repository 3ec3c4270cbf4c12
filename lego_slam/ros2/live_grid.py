"""Occupancy-grid mapping one scan at a time: the offline :func:`lego_slam.grid.build_map`, incrementally.

:class:`PoseHistory` keeps the recent poses of ``base_link`` (any pose
source: ``/odom_icp``, wheel odometry, ground truth) and gives the laser
pose at the first and the last beam of a scan exactly as
:func:`lego_slam.grid.scan_poses` does on the whole trajectory (its
interpolation only uses the two poses around a time).
:class:`LiveGridMapper` then integrates the scan with the same de-skewing
(:func:`~lego_slam.grid.beam_poses`), ray tracing and log-odds update as
the offline mapper, counting skipped scans under the same reasons.

No ROS import here.

Examples
--------
>>> import numpy as np
>>> h = PoseHistory()
>>> h.add(0.0, [0.0, 0.0, 0.0]), h.add(1.0, [1.0, 0.0, 0.0])
(True, True)
>>> start, end = h.laser_poses(0.5, sweep=0.25)
>>> start.tolist(), end.tolist()
([0.5, 0.0, 0.0], [0.75, 0.0, 0.0])
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import ArrayLike

from ..core.errors import MapError
from ..core.trajectory import Trajectory
from ..grid import GridSpec, LogOddsGrid, SensorModel, beam_poses, laser_poses

__all__ = ["PoseHistory", "LiveGridMapper"]


class PoseHistory:
    """The last ``maxlen`` poses of ``base_link`` (position + xyzw quaternion) with their stamps (time order).

    Poses are kept as the messages carry them (position, quaternion), like
    the reader's :class:`~lego_slam.core.trajectory.Trajectory`, so nothing is
    rounded on the way.
    """

    def __init__(self, maxlen: int = 2000, frame_id: str = "map") -> None:
        self.t: deque[float] = deque(maxlen=maxlen)
        self.pos: deque[np.ndarray] = deque(maxlen=maxlen)
        self.quat: deque[np.ndarray] = deque(maxlen=maxlen)
        self.frame_id = frame_id

    def __len__(self) -> int:
        return len(self.t)

    def add(self, stamp: float, pose: ArrayLike) -> bool:
        """Append a planar pose ``[x, y, yaw]`` (as :meth:`Trajectory.from_se2`); False if not newer."""
        one = Trajectory.from_se2(np.array([float(stamp)]), np.asarray(pose, dtype=float).reshape(1, 3))
        return self.add_pos_quat(stamp, one.positions[0], one.quaternions[0])

    def add_pos_quat(self, stamp: float, position: ArrayLike, quaternion: ArrayLike) -> bool:
        """Append a pose as position ``(3,)`` metres and quaternion ``(4,)`` xyzw; False if not newer."""
        if self.t and not stamp > self.t[-1]:
            return False
        self.t.append(float(stamp))
        self.pos.append(np.asarray(position, dtype=float).reshape(3))
        self.quat.append(np.asarray(quaternion, dtype=float).reshape(4))
        return True

    def covers(self, stamp: float) -> bool:
        return bool(self.t) and self.t[-1] >= stamp

    def laser_poses(
        self, stamp: float, sweep: float = 0.0, T_base_laser: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Laser pose at ``stamp`` and, when ``sweep > 0``, at ``stamp + sweep`` (NaN outside the history)."""
        if len(self) < 2:
            return np.full(3, np.nan), None
        traj = Trajectory(
            np.asarray(self.t), np.asarray(self.pos), np.asarray(self.quat), frame_id=self.frame_id
        )
        start = laser_poses(traj, np.array([stamp]), T_base_laser)[0][0]
        if not sweep > 0:
            return start, None
        end = laser_poses(traj, np.array([stamp + sweep]), T_base_laser)[0][0]
        return start, end


class LiveGridMapper:
    """A log-odds grid fed one scan at a time, as :func:`lego_slam.grid.build_map` (``accumulate``).

    Parameters
    ----------
    spec : GridSpec, optional — default: the report's 20 × 20 m at 5 cm, centred
    model : SensorModel, optional
    """

    def __init__(self, spec: GridSpec | None = None, model: SensorModel | None = None) -> None:
        self.grid = LogOddsGrid(spec or GridSpec(), model or SensorModel())
        self.n_integrated = 0
        self.skipped: dict[str, int] = {}
        self.last_stamp: float | None = None

    def _skip(self, reason: str) -> bool:
        self.skipped[reason] = self.skipped.get(reason, 0) + 1
        return False

    def integrate(
        self,
        stamp: float,
        ranges: np.ndarray,
        angles: np.ndarray,
        range_min: float,
        range_max: float,
        start: np.ndarray,
        end: np.ndarray | None = None,
    ) -> bool:
        """Integrate one scan taken from laser pose ``start`` (and ``end`` at its last beam); False if skipped."""
        pose = np.asarray(start, dtype=float)
        if end is not None and np.isfinite(end).all():
            pose = beam_poses(pose, end, len(ranges))
        if not np.isfinite(pose).all():
            return self._skip("no pose")
        try:
            rays = self.grid.rays(ranges, angles, pose, range_min, range_max)
        except MapError as exc:
            return self._skip("no usable beam" if "no usable beam" in str(exc) else "laser outside the grid")
        self.grid.apply(rays)
        self.n_integrated += 1
        self.last_stamp = float(stamp)
        return True

    def occupancy(self) -> np.ndarray:
        """(H, W) int8: −1 / 0 / 100."""
        return self.grid.to_occupancy()
