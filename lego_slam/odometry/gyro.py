"""Heading from wheels *and* gyro: a Kalman filter with gyro bias estimation.

Wheel odometry gets the heading wrong systematically (track width, unequal
wheels, slip in turns); a gyro measures turning directly but drifts with its
bias.  The two errors are complementary: the wheels are nearly perfect when
the robot stands still or drives straight, exactly when the gyro's bias is
easiest to see.

The filter runs over windows of ``window`` seconds.  State: heading ``θ``,
gyro bias ``b`` and the last reading's quantisation error ``e`` (rad, rad/s,
rad), covariance ``P``.  Per window ``[t0, t1]``:

* **predict** with the gyro's angle change ``Δg`` (the EV3 reports an
  integrated angle in whole degrees; a rate is integrated if no angle is
  given): ``θ1 = θ0 + Δg − b·T + e0 − e1``, where ``e`` is the quantisation
  error of a reading — kept in the state, because it does not accumulate:
  it cancels between consecutive windows; the state is augmented with a clone
  of ``θ0``; process noise: angle random walk, scale-factor uncertainty
  ``∝ |Δg|``, bias random walk;
* **update** with the wheels' heading change ``Δw = θ1 − θ0 + v``, whose
  noise grows with the turn (``wheel_turn_frac·|Δw|``) and the distance
  driven (``wheel_curv_deg_per_m·|Δs|``) above a small floor;
* drop the clone.

Positions then follow the wheel arc lengths along the fused heading.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..core import geometry as geo
from ..core.errors import RecordingError
from ..core.trajectory import Trajectory
from .diffdrive import WheelReadings, body_increments, wheel_increments
from .params import DiffDriveParams

DEG = np.pi / 180.0


@dataclass(frozen=True)
class GyroFusionConfig:
    """Noise model of the heading filter (degrees and seconds, as data sheets state them).

    The defaults trust the wheels' heading change fully only when the robot
    stands still (zero-velocity update: the wheels then *know* it does not
    turn, and the gyro's drift is pure bias); while driving, the wheels'
    heading evidence is weak (``wheel_turn_frac`` of the turn, plus
    ``wheel_curv_deg_per_m`` per metre: slip and unequal wheels bend the
    wheel heading by degrees per metre on the EV3).  Trusting the wheels more
    while driving lets their systematic errors leak into the bias estimate.
    """

    window: float = 0.5
    gyro_noise_deg_s: float = 0.3
    gyro_scale_std: float = 0.005
    angle_resolution_deg: float = 1.0
    bias_init_deg_s: float = 0.1
    bias_walk_deg_s_sqrt_s: float = 0.003
    wheel_sigma0_deg: float = 0.05
    wheel_turn_frac: float = 1.0
    wheel_curv_deg_per_m: float = 50.0


@dataclass(frozen=True)
class GyroReadings:
    """The yaw gyro's readings over a run (e.g. from :func:`imu_yaw`).

    Attributes
    ----------
    stamps : (G,) float
        Seconds.
    angle : (G,) float or None
        The gyro's integrated angle output, radians.
    rate : (G,) float or None
        Yaw rate, rad/s; used when no angle is given.
    """

    stamps: np.ndarray
    angle: np.ndarray | None = None
    rate: np.ndarray | None = None


@dataclass(frozen=True)
class HeadingFusion:
    """Output of :func:`fuse_heading`.

    Attributes
    ----------
    trajectory : Trajectory — fused poses at the wheel stamps (frame ``odom``)
    stamps : (W+1,) float — window boundaries, seconds
    heading, heading_std : (W+1,) float — rad, continuous (not wrapped)
    bias, bias_std : (W+1,) float — estimated gyro bias, rad/s
    config : GyroFusionConfig
    """

    trajectory: Trajectory
    stamps: np.ndarray
    heading: np.ndarray
    heading_std: np.ndarray
    bias: np.ndarray
    bias_std: np.ndarray
    config: GyroFusionConfig

    def to_dict(self) -> dict:
        return {
            "config": asdict(self.config),
            "final_bias_deg_s": float(np.degrees(self.bias[-1])),
            "final_heading_std_deg": float(np.degrees(self.heading_std[-1])),
            "windows": len(self.stamps) - 1,
        }


def gyro_angle_track(
    stamps: np.ndarray, *, angle: np.ndarray | None = None, rate: np.ndarray | None = None
) -> np.ndarray:
    """Continuous gyro angle ``(G,)`` rad: the unwrapped angle output, or the integrated rate."""
    stamps = np.asarray(stamps, dtype=float)
    if angle is not None and np.all(np.isfinite(angle)):
        return np.unwrap(np.asarray(angle, dtype=float))
    if rate is None:
        raise RecordingError("gyro: neither an angle nor a rate is available")
    r = np.asarray(rate, dtype=float)
    return np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(stamps))])


def _windows(stamps: np.ndarray, window: float) -> np.ndarray:
    idx, k0 = [0], 0
    for k in range(1, len(stamps)):
        if stamps[k] - stamps[k0] >= window:
            idx.append(k)
            k0 = k
    if idx[-1] != len(stamps) - 1:
        idx.append(len(stamps) - 1)
    return np.array(idx)


def fuse_heading(
    wheels: WheelReadings,
    params: DiffDriveParams,
    gyro: GyroReadings,
    *,
    config: GyroFusionConfig | None = None,
    name: str = "wheel + gyro odometry",
) -> HeadingFusion:
    """Fuse wheel odometry with a yaw gyro.

    Parameters
    ----------
    wheels : WheelReadings
        Stamps (seconds) and cumulative ``[left, right]`` wheel positions (rad or ticks).
    params : DiffDriveParams
    gyro : GyroReadings
        Stamps (seconds) and the integrated angle (rad) or the rate (rad/s).
    config : GyroFusionConfig, optional
        The filter's noise model (default :class:`GyroFusionConfig`).
    name : str
        Name of the fused trajectory.

    Raises
    ------
    RecordingError
        Gyro and wheels do not overlap in time, or no gyro data.
    """
    cfg = config or GyroFusionConfig()
    ts = np.asarray(wheels.stamps, dtype=float)
    g_at = _gyro_at(ts, gyro)
    ds, dth_w = body_increments(wheel_increments(wheels.positions, params, units=wheels.units), params)
    cum_w = np.concatenate([[0.0], np.cumsum(dth_w)])
    cum_s = np.concatenate([[0.0], np.cumsum(np.abs(ds))])
    win = _windows(ts, cfg.window)

    var_q = (cfg.angle_resolution_deg * DEG) ** 2 / 12.0
    x = np.array([0.0, 0.0, 0.0])  # heading, bias, quantisation error of the last gyro reading
    P = np.diag([0.0, (cfg.bias_init_deg_s * DEG) ** 2, var_q])
    heading = np.empty(len(ts))
    heading[0] = 0.0
    out_t, out_h, out_hs, out_b, out_bs = [ts[0]], [0.0], [0.0], [0.0], [np.sqrt(P[1, 1])]
    H = np.array([1.0, 0.0, 0.0, -1.0])
    for k0, k1 in zip(win[:-1], win[1:]):
        T = ts[k1] - ts[k0]
        dg = g_at[k1] - g_at[k0]
        dw = cum_w[k1] - cum_w[k0]
        dist = cum_s[k1] - cum_s[k0]
        # predict: θ1 = θ0 + Δg − b·T + e0 − e1 − n, augmented with a clone of θ0
        F = np.array([[1.0, -T, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
        Gn = np.array([[-1.0, 0.0, -1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
        Qn = np.diag(
            [
                (cfg.gyro_noise_deg_s * DEG) ** 2 * T + (cfg.gyro_scale_std * dg) ** 2,
                (cfg.bias_walk_deg_s_sqrt_s * DEG) ** 2 * T,
                var_q,
            ]
        )
        xa = np.array([x[0] + dg - x[1] * T + x[2], x[1], 0.0, x[0]])
        Pa = F @ P @ F.T + Gn @ Qn @ Gn.T
        # update with the wheels' heading change Δw = θ1 − θ0 + v
        R = (cfg.wheel_sigma0_deg * DEG) ** 2 + (cfg.wheel_turn_frac * dw) ** 2
        R += (cfg.wheel_curv_deg_per_m * DEG * dist) ** 2
        S = H @ Pa @ H + R
        K = Pa @ H / S
        xa = xa + K * (dw - (xa[0] - xa[3]))
        Pa = Pa - np.outer(K, H @ Pa)
        # headings inside the window: gyro shape, bias removed, correction spread linearly
        seg = slice(k0, k1 + 1)
        frac = (ts[seg] - ts[k0]) / T if T > 0 else np.zeros(k1 - k0 + 1)
        pred = heading[k0] + (g_at[seg] - g_at[k0]) - x[1] * (ts[seg] - ts[k0])
        heading[seg] = pred + frac * (xa[0] - pred[-1])
        x = xa[:3]
        P = Pa[:3, :3]
        out_t.append(ts[k1])
        out_h.append(x[0])
        out_hs.append(np.sqrt(P[0, 0]))
        out_b.append(x[1])
        out_bs.append(np.sqrt(P[1, 1]))
    traj = _along_heading(ts, ds, heading, name)
    traj.meta.update(params=params.to_dict(), gyro_fusion=asdict(cfg))
    return HeadingFusion(
        traj, np.array(out_t), np.array(out_h), np.array(out_hs), np.array(out_b), np.array(out_bs), cfg
    )


def gyro_only_odometry(
    wheels: WheelReadings,
    params: DiffDriveParams,
    gyro: GyroReadings,
    *,
    name: str = "wheels + raw gyro heading",
) -> Trajectory:
    """The baseline: wheel arc lengths along the raw gyro heading (no bias estimation).

    Inputs as in :func:`fuse_heading`; raises :class:`RecordingError` like it.
    """
    ts = np.asarray(wheels.stamps, dtype=float)
    h = _gyro_at(ts, gyro)
    ds, _ = body_increments(wheel_increments(wheels.positions, params, units=wheels.units), params)
    return _along_heading(ts, ds, h - h[0], name)


def _gyro_at(ts: np.ndarray, gyro: GyroReadings) -> np.ndarray:
    """The gyro's continuous angle (rad) at the wheel stamps ``ts`` (N,), held outside its span.

    Raises :class:`RecordingError` when gyro and wheels do not overlap in time.
    """
    gs = np.asarray(gyro.stamps, dtype=float)
    g = gyro_angle_track(gs, angle=gyro.angle, rate=gyro.rate)
    if len(gs) < 2 or gs[-1] <= ts[0] or gs[0] >= ts[-1]:
        raise RecordingError(
            f"gyro ({gs[0] if len(gs) else float('nan'):.3f}.. s) and wheel readings "
            f"({ts[0]:.3f}..{ts[-1]:.3f} s) do not overlap in time"
        )
    return np.interp(ts, gs, g)


def _along_heading(ts: np.ndarray, ds: np.ndarray, heading: np.ndarray, name: str) -> Trajectory:
    """Trajectory (frame ``odom``) of the arc lengths ``ds`` (N-1,) m driven at the mid-step ``heading`` (N,) rad."""
    hm = 0.5 * (heading[1:] + heading[:-1])
    xy = np.vstack([[0.0, 0.0], np.cumsum(np.column_stack([ds * np.cos(hm), ds * np.sin(hm)]), 0)])
    return Trajectory.from_se2(ts, np.column_stack([xy, heading]), frame_id="odom", name=name)


def imu_yaw(imu) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """``(stamps, angle or None, rate)`` of the yaw axis of an :class:`~lego_slam.io.types.ImuStream`.

    ``GyroReadings(*imu_yaw(imu))`` is the input :func:`fuse_heading` takes.
    """
    q = np.asarray(imu.orientations, dtype=float)
    angle = None
    if q.size and np.all(np.isfinite(q)) and np.all(np.linalg.norm(q, axis=1) > 0.5):
        angle = np.asarray(geo.yaw_from_quat(q), dtype=float).reshape(-1)
    return np.asarray(imu.stamps, dtype=float), angle, np.asarray(imu.angular_velocity, dtype=float)[:, 2]
