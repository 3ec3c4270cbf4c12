"""Every figure of the report, and the comparison plots, rebuilt from the bundled data.

:func:`make_figures` writes PNG/GIF files with stable names into a folder, each
atomically, and an index ``figures.md`` (caption + the numbers behind the
figure).  The report's figures (numbers as in the report; 1 and 8 are photos):

======================================  ============================================================
file                                    what
======================================  ============================================================
``fig02_icp_convergence.gif``           ICP iterations on the report's synthetic case (1 m, 2 m, 30°)
``fig03_first_icp_map.png``             the first lidar map: report's scan-to-scan ICP, "threshold" map
``fig04_final_lidar_map.png``           the final map: pose-graph SLAM poses, Bresenham log-odds grid
``fig05_aruco_detection.png``           markers detected in a room_spin frame, with their axes
``fig06_marker_positions.png``          marker positions from the report's ``updateMap`` (room_spin)
``fig07_first_marker_map.png``          the first marker-map attempt while driving (room_loop)
``fig09_localisation.png``              camera localisation against the optimised marker map
``comparison_trajectories.png``         every method's trajectory on room_loop against the truth
``comparison_errors.png``               their position error over time
``comparison_maps.png``                 the lidar map each trajectory gives, scored
======================================  ============================================================

Figures are plain matplotlib figures from :mod:`lego_slam.viz`; the work is done by
the same functions the notebooks call.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ..core import data
from ..core import geometry as geo
from ..core.atomic import atomic_path, write_text
from ..grid import GridSpec, anchor_start, scan_poses, threshold_map
from ..io import open_recording
from ..sim.world import load_world
from ..viz.grid import plot_maps, plot_occupancy
from ..viz.markers import plot_marker_maps
from ..viz.trajectories import plot_errors_over_time, plot_trajectories
from .comparison import compare_methods

__all__ = ["FIGURES", "FigureSpec", "first_lidar_map", "make_figures"]

ROOM = (-0.3, 5.3, -0.3, 4.3)  # zoom box of the room pictures, metres


@dataclass(frozen=True)
class FigureSpec:
    """One figure: file name, caption, and ``make(ctx) -> (figure or animation, notes)``."""

    filename: str
    caption: str
    make: Callable


class _Context:
    """Recordings and results shared between figures (computed once, on first use)."""

    def __init__(self, progress: bool = False) -> None:
        self.progress = progress

    @cached_property
    def world(self):
        return load_world(data.path("worlds/room.yaml"))

    @cached_property
    def loop(self):
        return open_recording(data.path("bags/room_loop"))

    @cached_property
    def spin(self):
        return open_recording(data.path("bags/room_spin"))

    @cached_property
    def truth_markers(self):
        from ..marker_slam import true_map  # cv2 + scipy: slow to import

        return true_map(self.world)

    @cached_property
    def spin_obs(self):
        from ..marker_slam import observe_recording  # cv2 + scipy: slow to import

        t = self.truth_markers
        return observe_recording(self.spin, t.size, t.dictionary, progress=self.progress)

    @cached_property
    def loop_obs(self):
        from ..marker_slam import observe_recording  # cv2 + scipy: slow to import

        t = self.truth_markers
        return observe_recording(self.loop, t.size, t.dictionary, progress=self.progress)

    @cached_property
    def comparison(self):
        return compare_methods(self.loop, self.world, progress=self.progress)


def _icp_gif(ctx):
    from ..icp import ICPConfig, icp  # scipy: slow to import
    from ..icp.synthetic import room_scan  # scipy: lego_slam.icp's __init__ imports it
    from ..viz.icp import animate_icp  # scipy: slow to import

    truth = np.array([1.0, 2.0, np.deg2rad(30.0)])
    src = room_scan([0.0, 0.0, 0.0], n_beams=360)
    dst = geo.transform_points(truth, src)
    cfg = ICPConfig(method="p2p", correspondence="nn", max_distance=np.inf, max_iterations=100)
    res = icp(src, dst, config=cfg, history=True)
    err = np.abs(res.pose - truth)
    anim = animate_icp(src, dst, res, max_frames=16)
    return anim, f"point-to-point ICP, {res.iterations} iterations, final error {err[:2].max():.1e} m"


def first_lidar_map(rec, *, progress: bool = False):
    """Report figure 3: the first lidar map — the report's scan-to-scan ICP poses in its thresholded mapper.

    The report's pipeline of day 3: point-to-point ICP with nearest-neighbour matches, each
    scan onto the previous one, from rest (no wheel prior), and the map of day 6 that marks
    free only the cells near each beam's end (:func:`lego_slam.grid.threshold_map`). Scans
    are thinned to one point per 5 cm before matching.

    Parameters
    ----------
    rec : Recording
        A recording with scans, a ``base_link → laser`` mount and a ground truth (to place
        the start; nothing else is taken from it).
    progress : bool
        Show a progress bar over the scans.

    Returns
    -------
    (Figure, str)
        The map with the path, and a caption.
    """
    from ..icp import ICPConfig  # scipy: slow to import
    from ..icp.odometry import LidarOdometryConfig, odometry_from_recording  # scipy: slow to import
    from ..slam.pipeline import laser_mount  # scipy: slow to import

    cfg = LidarOdometryConfig(
        mode="scan2scan", prior="none", voxel=0.05,
        icp=ICPConfig(method="p2p", correspondence="nn", max_distance=0.5, max_iterations=30),
    )  # fmt: skip
    lo = odometry_from_recording(rec, config=cfg, use_odometry=False, progress=progress)
    scans = rec.scan()
    traj = anchor_start(lo.trajectory, rec.ground_truth)
    start, _ = scan_poses(traj, scans, laser_mount(rec, scans))
    spec = GridSpec.centred((20.0, 20.0), 0.05)
    occ = threshold_map(scans, start, spec=spec, radius=4.0)
    fig = plot_occupancy(
        occ, spec, path=start[:, :2], box=(-3, 8, -3, 7), title="report figure 3: the first lidar map"
    )
    ax = fig.axes[0]
    ax.lines[-1].set_label("the robot's path by this ICP")
    ax.legend(loc="lower right", fontsize=8)
    return (
        fig,
        f"scan-to-scan point-to-point ICP from rest, no wheel prior; {int(lo.fallback.sum())} fallbacks",
    )


def _first_map(ctx):
    return first_lidar_map(ctx.loop, progress=ctx.progress)


def _final_map(ctx):
    c = ctx.comparison
    name = "pose-graph SLAM"
    s = c.scores[name]
    path = c.aligned[name].positions[:, :2]
    title = f"{name}: precision {s.occupied_precision:.2f}, recall {s.occupied_recall:.2f}"
    fig = plot_occupancy(c.maps[name], c.spec, path=path, box=ROOM, title=title)
    return fig, f"{c.slam.slam.n_loops} loop closures, {len(c.slam.slam.keyframes)} keyframes; {s}"


def _aruco(ctx):
    import cv2  # cv2: slow to import
    import matplotlib.pyplot as plt  # matplotlib: slow to import

    from ..aruco import MarkerDetector, estimate_poses  # cv2: slow to import
    from ..camera import CameraModel  # cv2: slow to import
    from ..viz.camera import draw_markers  # cv2: slow to import

    rec = ctx.spin
    images = rec.image()
    cam = CameraModel.from_camera_info(rec.camera())
    det = MarkerDetector(ctx.truth_markers.dictionary)
    frame = images.frame(90)
    found = det.detect(frame)
    poses = estimate_poses(found, ctx.truth_markers.size, cam)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.imshow(cv2.cvtColor(draw_markers(frame, found, poses, cam), cv2.COLOR_BGR2RGB))
    ax.set_title(f"room_spin, t = {images.stamps[90] - rec.start:.1f} s: ids {sorted(found.ids.tolist())}")
    ax.axis("off")
    fig.tight_layout()
    return fig, f"{len(found)} markers detected, distances " + ", ".join(
        f"{p.distance:.2f}" for p in poses
    ) + " m"


def _aligned(mm, truth):
    from ..marker_slam import map_error  # cv2 + scipy: slow to import

    e = map_error(mm, truth)
    return mm.transformed(e.T_true_est, truth.frame_id), e


def _marker_positions(ctx):
    from ..marker_slam import baseline_map  # cv2 + scipy: slow to import

    base, e = _aligned(baseline_map(ctx.spin_obs).map, ctx.truth_markers)
    fig = plot_marker_maps({"truth": ctx.truth_markers, "report's updateMap": base}, ctx.world)
    fig.axes[0].set_title("marker positions in global coordinates (room_spin)")
    return fig, f"updateMap on a 360° turn: {len(base)} markers, position RMSE {100 * e.position_rmse:.1f} cm"


def _first_marker_map(ctx):
    from ..marker_slam import baseline_map  # cv2 + scipy: slow to import

    base, e = _aligned(baseline_map(ctx.loop_obs).map, ctx.truth_markers)
    fig = plot_marker_maps({"truth": ctx.truth_markers, "updateMap while driving": base}, ctx.world)
    fig.axes[0].set_title("first marker-map attempt (room_loop: few markers per frame)")
    per = np.bincount(ctx.loop_obs.frame).mean()
    return (
        fig,
        f"{per:.1f} markers per frame; {len(base)} markers, position RMSE {100 * e.position_rmse:.1f} cm",
    )


def _localisation(ctx):
    import matplotlib.pyplot as plt  # matplotlib: slow to import

    from ..marker_slam import (  # cv2 + scipy: slow to import
        BundleConfig,
        MapperConfig,
        build_marker_map,
        localize,
        map_error,
    )

    obs, rec = ctx.spin_obs, ctx.spin
    room = MapperConfig(bundle=BundleConfig(common_height=True, vertical=True), walls=True)
    mm = build_marker_map(obs, room).map
    loc = localize(obs, mm)
    A = map_error(mm, ctx.truth_markers).T_true_est
    ok = loc.located
    est = A @ loc.T_map_cam[ok] @ np.linalg.inv(obs.T_base_cam)
    gt = rec.ground_truth.interpolate(obs.stamps[ok]).matrices
    d = np.linalg.norm(est[:, :2, 3] - gt[:, :2, 3], axis=1)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4), gridspec_kw={"width_ratios": [1, 1.4]})
    plot_marker_maps({"optimised marker map": mm.transformed(A, "map")}, ctx.world, ax=a1, normals=0.1)
    a1.plot(gt[:, 0, 3], gt[:, 1, 3], "k-", lw=2, label="truth")
    a1.plot(est[:, 0, 3], est[:, 1, 3], "r.", ms=2, label="localised base_link")
    a1.legend(fontsize=7)
    a1.set_title("localisation against the marker map")
    a2.plot(obs.stamps[ok] - obs.stamps[0], 100 * d, ".", ms=3)
    a2.set(xlabel="time [s]", ylabel="position error [cm]", title=f"{ok.sum()}/{obs.n_frames} frames located")
    a2.grid(True, alpha=0.3)
    fig.tight_layout()
    return (
        fig,
        f"median {100 * np.median(d):.1f} cm, RMS {100 * np.sqrt(np.mean(d**2)):.1f} cm (base_link, planar)",
    )


def _cmp_trajectories(ctx):
    c = ctx.comparison
    ref = c.reference.with_name("ground truth")
    fig = plot_trajectories(list(c.aligned.values()), ref, align=None, title="room_loop, ATE-aligned")
    for wall in ctx.world.walls:
        fig.axes[0].plot(wall[:, 0], wall[:, 1], color="0.7", lw=2, zorder=0)
    return fig, c.to_markdown()


def _cmp_errors(ctx):
    c = ctx.comparison
    res = [c.table.results[n]["ate"] for n in c.runs]
    fig = plot_errors_over_time(res)
    fig.axes[0].set_yscale("log")
    fig.axes[0].set_title("position error after the ATE fit (room_loop)")
    return fig, ""


def _cmp_maps(ctx):
    c = ctx.comparison
    names = ["wheel odometry", "ICP odometry", "pose-graph SLAM", "ground-truth poses"]
    fig = plot_maps({n: c.maps[n] for n in names}, c.spec, scores=c.scores, box=ROOM, ncols=4, panel_size=3.2)
    return fig, ""


FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec("fig02_icp_convergence.gif", "Report fig. 2 — ICP convergence on the synthetic case", _icp_gif),
    FigureSpec("fig03_first_icp_map.png", "Report fig. 3 — the first ICP map", _first_map),
    FigureSpec("fig04_final_lidar_map.png", "Report fig. 4 — the final lidar map (pose-graph SLAM)", _final_map),
    FigureSpec("fig05_aruco_detection.png", "Report fig. 5 — ArUco detection and marker axes", _aruco),
    FigureSpec("fig06_marker_positions.png", "Report fig. 6 — marker positions in global coordinates", _marker_positions),
    FigureSpec("fig07_first_marker_map.png", "Report fig. 7 — the first marker-map attempt", _first_marker_map),
    FigureSpec("fig09_localisation.png", "Report fig. 9 — localisation against the markers", _localisation),
    FigureSpec("comparison_trajectories.png", "Comparison — trajectories on room_loop", _cmp_trajectories),
    FigureSpec("comparison_errors.png", "Comparison — position error over time", _cmp_errors),
    FigureSpec("comparison_maps.png", "Comparison — the map each trajectory gives", _cmp_maps),
)  # fmt: skip


def _save(obj, path: Path, dpi: int) -> None:
    """Save a figure (PNG) or an animation (GIF) atomically, then close it."""
    import matplotlib.pyplot as plt  # matplotlib: slow to import

    with atomic_path(path) as tmp:
        if path.suffix == ".gif":
            from ..viz.icp import save_gif  # scipy: slow to import

            save_gif(obj, tmp, fps=3)
            fig = obj._fig
        else:
            obj.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight")
            fig = obj
    plt.close(fig)


def make_figures(
    out: str | os.PathLike[str],
    *,
    only: Sequence[str] | None = None,
    dpi: int = 80,
    progress: bool = False,
) -> list[Path]:
    """Write the figures (all, or the file names/stems in ``only``) and ``figures.md`` into ``out``.

    Returns the paths written (the index last).  Raises ``ValueError`` for an unknown name.
    """
    wanted = list(FIGURES)
    if only:
        known = {f.filename: f for f in FIGURES} | {Path(f.filename).stem: f for f in FIGURES}
        bad = [n for n in only if n not in known]
        if bad:
            raise ValueError(f"unknown figure(s) {bad}; known: {[Path(f.filename).stem for f in FIGURES]}")
        wanted = [known[n] for n in only]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ctx = _Context(progress)
    written, index = (
        [],
        ["# Figures", "", "Regenerate with `lego-slam figures --out DIR` (bundled data only).", ""],
    )
    steps = wanted
    if progress:
        from tqdm.auto import tqdm  # tqdm: progress bars only

        steps = tqdm(wanted, desc="figures", unit="figure")
    for spec in steps:
        obj, notes = spec.make(ctx)
        path = out / spec.filename
        _save(obj, path, dpi)
        written.append(path)
        index += [f"## {spec.caption}", "", f"![{spec.caption}]({spec.filename})", ""]
        if notes:
            index += [notes, ""]
    written.append(write_text(out / "figures.md", "\n".join(index)))
    return written
