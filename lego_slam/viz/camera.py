"""Pictures for the camera chapters: calibration coverage and errors, markers and their axes.

Plotting functions return a matplotlib ``Figure``; drawing functions return
a new BGR image (the input is never modified).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np


def _axes(ax, figsize=(6.4, 4.8)):
    import matplotlib.pyplot as plt  # matplotlib: slow to import

    if ax is None:
        fig, ax = plt.subplots(figsize=figsize)
    return ax.figure, ax


def plot_coverage(views: Sequence, size: tuple[int, int], *, outliers: Sequence = (), grid=(8, 6), ax=None):
    """Where the board corners fell in the image, one colour per view.

    Parameters
    ----------
    views : sequence of :class:`lego_slam.calibration.BoardView`
        Views used by the calibration.
    size : (width, height)
        Image size, pixels.
    outliers : sequence of BoardView
        Views rejected as outliers (drawn as grey crosses).
    grid : (columns, rows)
        Cells shaded when no corner fell in them.
    """
    from ..calibration import coverage  # cv2: slow to import

    fig, ax = _axes(ax)
    w, h = size
    gx, gy = grid
    hit = np.zeros((gy, gx), bool)
    for v in views:
        p = v.image_points
        hit[
            np.clip((p[:, 1] / h * gy).astype(int), 0, gy - 1),
            np.clip((p[:, 0] / w * gx).astype(int), 0, gx - 1),
        ] = True
    ax.imshow(~hit, extent=(0, w, h, 0), cmap="Reds", vmin=0, vmax=3, alpha=0.6, interpolation="nearest")
    import matplotlib  # matplotlib: slow to import
    from matplotlib.patches import Patch  # matplotlib: slow to import

    cmap = matplotlib.colormaps["viridis"]
    for k, v in enumerate(views):
        p = v.image_points
        ax.plot(p[:, 0], p[:, 1], ".", ms=3, color=cmap(k / max(1, len(views) - 1)))
    handles = [
        ax.plot(
            [],
            [],
            ".",
            ms=6,
            color=cmap(0.5),
            label=f"a detected corner ({len(views)} views, one colour each)",
        )[0],
        Patch(color=matplotlib.colormaps["Reds"](1 / 3), alpha=0.6, label="cell without any corner"),
    ]
    for v in outliers:
        (line,) = ax.plot(v.image_points[:, 0], v.image_points[:, 1], "x", ms=3, color="0.4")
        line.set_label(f"{v.name} (rejected)")
        handles.append(line)
    ax.set(xlim=(0, w), ylim=(h, 0), aspect="equal", xlabel="u [px]", ylabel="v [px]")
    ax.set_title(f"corner coverage: {100 * coverage(views, size, grid):.0f} % of {gx}x{gy} cells")
    ax.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(0.0, -0.15))
    return fig


def plot_view_errors(result, ax=None):
    """Bar chart of the RMS reprojection error of every view (rejected outliers in grey)."""
    fig, ax = _axes(ax, figsize=(7, 3))
    names = list(result.per_view_errors)
    errs = [result.per_view_errors[n] for n in names]
    ax.bar(names, errs, color="tab:blue", label="used")
    rej = [n for n, why in result.rejected.items() if why.startswith("outlier")]
    if rej:
        vals = [float(result.rejected[n].split("RMS error ")[1].split(" px")[0]) for n in rej]
        ax.bar(rej, vals, color="0.6", label="rejected")
    ax.axhline(result.rms, color="k", lw=1, ls="--", label=f"overall RMS {result.rms:.3f} px")
    ax.set(ylabel="RMS reprojection error [px]")
    ax.tick_params(axis="x", rotation=60, labelsize=8)
    ax.legend(fontsize=8)
    return fig


def draw_markers(
    image: np.ndarray, detection, poses: Sequence = (), camera=None, axis_length: float | None = None
):
    """A copy of ``image`` with the detected markers outlined and the axes of each pose.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) uint8
    detection : :class:`lego_slam.aruco.MarkerDetection`
    poses : sequence of :class:`lego_slam.aruco.MarkerPose`
        Drawn with ``cv2.drawFrameAxes`` (x red, y green, z blue); needs ``camera``.
    axis_length : float, optional
        Axis length in metres (default: half the marker side).
    """
    out = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()
    if len(detection):
        corners = [c.reshape(1, 4, 2).astype(np.float32) for c in detection.corners]
        cv2.aruco.drawDetectedMarkers(out, corners, detection.ids.reshape(-1, 1))
    for p in poses:
        if camera is None:
            raise ValueError("draw_markers needs the camera to draw pose axes")
        length = axis_length if axis_length is not None else p.size / 2
        colour = (0, 165, 255) if p.ambiguous else None
        cv2.drawFrameAxes(out, camera.K, camera.D, p.rvec, p.tvec, length, 2)
        if colour is not None:
            uv = camera.project(p.tvec[None])[0]
            cv2.putText(out, "?", (int(uv[0]) + 4, int(uv[1]) - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.6, colour, 2)
    return out


def plot_pose_errors(table: dict, *, ax_pos=None, ax_ang=None):
    """Marker pose error against distance, one line per viewing angle.

    Parameters
    ----------
    table : dict
        ``{"distance": (N,), "angle": (N,), "position_error": (N,) m, "angle_error": (N,) deg}``.
    """
    import matplotlib.pyplot as plt  # matplotlib: slow to import

    if ax_pos is None or ax_ang is None:
        fig, (ax_pos, ax_ang) = plt.subplots(1, 2, figsize=(10, 3.6))
    else:
        fig = ax_pos.figure
    d, a = np.asarray(table["distance"]), np.asarray(table["angle"])
    for ang in np.unique(a):
        m = a == ang
        order = np.argsort(d[m])
        ax_pos.plot(
            d[m][order], 100 * np.asarray(table["position_error"])[m][order], "o-", label=f"{ang:g} deg"
        )
        ax_ang.plot(d[m][order], np.asarray(table["angle_error"])[m][order], "o-", label=f"{ang:g} deg")
    ax_pos.axhline(1.0, color="k", ls="--", lw=1)
    ax_ang.axhline(2.0, color="k", ls="--", lw=1)
    ax_pos.set(xlabel="distance (m)", ylabel="position error (cm)", title="marker position")
    ax_ang.set(xlabel="distance (m)", ylabel="orientation error (deg)", title="marker orientation")
    ax_ang.legend(title="viewing angle", fontsize=8)
    return fig


def draw_board_view(image: np.ndarray, view, radius: int = 3):
    """A copy of ``image`` with the detected board corners of ``view`` (a ``BoardView``) marked in order."""
    out = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()
    pts = view.image_points
    n = len(pts)
    for k, (u, v) in enumerate(pts):
        hue = int(120 * k / max(1, n - 1))  # red (first) to blue (last): shows the corner order
        colour = cv2.cvtColor(np.uint8([[[hue, 255, 255]]]), cv2.COLOR_HSV2BGR)[0, 0].tolist()
        cv2.circle(out, (int(round(u)), int(round(v))), radius, colour, 1, cv2.LINE_AA)
    return out


def plot_distortion_field(camera, *, step: int = 40, ax=None):
    """How far the lens moves each pixel: arrows from the ideal (pinhole) to the distorted position.

    Parameters
    ----------
    camera : :class:`lego_slam.camera.CameraModel`
    step : int
        Grid spacing, pixels.
    """
    fig, ax = _axes(ax)
    u, v = np.meshgrid(np.arange(step / 2, camera.width, step), np.arange(step / 2, camera.height, step))
    ideal = np.stack([u.ravel(), v.ravel()], axis=1)
    xy = (ideal - camera.K[:2, 2]) / np.diag(camera.K)[:2]
    distorted = camera.project(np.hstack([xy, np.ones((len(xy), 1))]))
    d = distorted - ideal
    mag = np.hypot(d[:, 0], d[:, 1])
    q = ax.quiver(ideal[:, 0], ideal[:, 1], d[:, 0], d[:, 1], mag, angles="xy", scale_units="xy", scale=0.2)
    fig.colorbar(q, ax=ax, label="displacement [px]")
    ax.set(xlim=(0, camera.width), ylim=(camera.height, 0), aspect="equal", xlabel="u [px]", ylabel="v [px]")
    ax.set_title(f"lens distortion ({camera.distortion_model}), arrows x5; max {mag.max():.1f} px")
    return fig


def draw_axes(image: np.ndarray, camera, T_cam_m: np.ndarray, length: float, thickness: int = 2):
    """A copy of ``image`` with the axes of one pose ``T_cam_m`` (4, 4) drawn (x red, y green, z blue)."""
    out = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()
    rvec = cv2.Rodrigues(np.asarray(T_cam_m, dtype=np.float64)[:3, :3])[0]
    cv2.drawFrameAxes(
        out, camera.K, camera.D, rvec, np.asarray(T_cam_m, dtype=np.float64)[:3, 3], length, thickness
    )
    return out
