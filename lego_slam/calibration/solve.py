"""Camera calibration from board images: ``cv2.calibrateCamera`` with rejection of bad views.

The steps are those of ROS's ``camera_calibration`` and OpenCV's sample:
find the board in every image (sub-pixel corners), solve for ``K``, ``D``
and one board pose per view, then look at each view's RMS reprojection
error.  A view far worse than the others (blur, a mis-ordered corner, a
board that moved) drags every parameter; it is dropped and the camera
re-solved, until no view stands out.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..camera import CameraModel
from ..core.errors import CalibrationError
from ..core.geometry import make_transform
from .boards import BoardDetector, BoardSpec, BoardView

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm"}


def parse_flags(flags: int | str | Iterable[str] | None) -> int:
    """``cv2.calibrateCamera`` flags from an int, ``"FIX_ASPECT_RATIO,ZERO_TANGENT_DIST"`` or names.

    Names may omit the ``CALIB_`` prefix.  Unknown names raise :class:`CalibrationError`.

    >>> parse_flags("FIX_ASPECT_RATIO") == cv2.CALIB_FIX_ASPECT_RATIO
    True
    """
    if flags is None or flags == "":
        return 0
    if isinstance(flags, int | np.integer):
        return int(flags)
    names = flags.split(",") if isinstance(flags, str) else list(flags)
    value = 0
    for raw in names:
        name = raw.strip().upper()
        key = name if name.startswith("CALIB_") else "CALIB_" + name
        if not name or not hasattr(cv2, key) or key.startswith("CALIB_CB_") or key.startswith("CALIB_HAND"):
            raise CalibrationError(
                f"unknown calibration flag {raw!r} (e.g. FIX_ASPECT_RATIO, RATIONAL_MODEL)"
            )
        value |= int(getattr(cv2, key))
    return value


def image_files(inputs: str | os.PathLike[str] | Sequence[str | os.PathLike[str]]) -> list[Path]:
    """Image files named by ``inputs``: files as given, folders expanded (sorted, by suffix)."""
    if isinstance(inputs, str | os.PathLike):
        inputs = [inputs]
    out: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            found = sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in IMAGE_SUFFIXES)
            if not found:
                raise CalibrationError(f"{p}: folder holds no images ({', '.join(sorted(IMAGE_SUFFIXES))})")
            out.extend(found)
        elif p.is_file():
            out.append(p)
        else:
            raise CalibrationError(f"{p}: no such image file or folder")
    if not out:
        raise CalibrationError("no calibration images given")
    return out


@dataclass
class CalibrationResult:
    """What a calibration found, and from what.

    Attributes
    ----------
    camera : CameraModel
        The calibrated camera (``K``, ``D``, size, ``P`` for ``alpha = 0``).
    rms : float
        RMS reprojection error over all corners of the used views, pixels.
    per_view_errors : dict str → float
        RMS reprojection error of each used view, pixels.
    used : list of str
        Images that entered the final solution.
    rejected : dict str → str
        Images left out, with the reason (no board, too few corners, outlier view).
    views : list of BoardView
        The used views (corners and board points).
    outlier_views : list of BoardView
        Views found but dropped as outliers (for the coverage plot).
    extrinsics : list of (4, 4) float64
        ``T_cam_board`` of each used view.
    std_intrinsics : (k,) float64
        Standard deviations of ``fx, fy, cx, cy, k1, k2, p1, p2, k3, ...``.
    board : BoardSpec
    flags : int
        ``cv2.calibrateCamera`` flags used.
    """

    camera: CameraModel
    rms: float
    per_view_errors: dict[str, float]
    used: list[str]
    rejected: dict[str, str]
    views: list[BoardView]
    outlier_views: list[BoardView]
    extrinsics: list[np.ndarray]
    std_intrinsics: np.ndarray
    board: BoardSpec
    flags: int = 0
    rounds: int = 1
    notes: list[str] = field(default_factory=list)

    @property
    def K(self) -> np.ndarray:
        return self.camera.K

    @property
    def D(self) -> np.ndarray:
        return self.camera.D

    def summary(self) -> str:
        """A few lines for the terminal: RMS, intrinsics, distortion, views."""
        c = self.camera
        lines = [
            f"board {self.board}, {len(self.used)} views used, {len(self.rejected)} rejected, "
            f"image {c.width}x{c.height}",
            f"RMS reprojection error {self.rms:.4f} px",
            f"fx {c.fx:.3f}  fy {c.fy:.3f}  cx {c.cx:.3f}  cy {c.cy:.3f}  (px)",
            f"distortion ({c.distortion_model}) " + " ".join(f"{d:.6g}" for d in c.D),
        ]
        lines += [f"  rejected {name}: {why}" for name, why in self.rejected.items()]
        return "\n".join(lines)


def detect_views(
    images: Iterable[str | os.PathLike[str] | tuple[str, np.ndarray]], board: str | BoardSpec
) -> tuple[list[BoardView], dict[str, str]]:
    """Find ``board`` in every image.

    ``images`` are paths or ``(name, array)`` pairs.  Returns the views found
    and ``{name: reason}`` for the images without a usable board.  Mixed image
    sizes raise :class:`CalibrationError` naming which images have which size.
    """
    det = BoardDetector(board)
    views: list[BoardView] = []
    failed: dict[str, str] = {}
    sizes: dict[tuple[int, int], list[str]] = {}
    for item in images:
        if isinstance(item, tuple):
            name, img = item
        else:
            name, img = Path(item).name, cv2.imread(str(item), cv2.IMREAD_GRAYSCALE)
            if img is None:
                failed[name] = "not a readable image"
                continue
        sizes.setdefault((img.shape[1], img.shape[0]), []).append(name)
        view, why = det.detect(img, name)
        if view is None:
            failed[name] = why
        else:
            views.append(view)
    if len(sizes) > 1:
        parts = [f"{w}x{h}: {', '.join(n[:4])}{' ...' if len(n) > 4 else ''}" for (w, h), n in sizes.items()]
        raise CalibrationError("calibration images differ in size (" + "; ".join(parts) + ")")
    return views, failed


def calibrate(
    images: str | os.PathLike[str] | Sequence,
    board: str | BoardSpec,
    *,
    flags: int | str | Iterable[str] | None = 0,
    reject_factor: float | None = 3.0,
    reject_min_px: float = 0.5,
    min_views: int = 3,
    max_rounds: int = 5,
    camera_name: str = "camera",
    frame_id: str = "camera_color_optical_frame",
) -> CalibrationResult:
    """Calibrate a camera from images of a board.

    Parameters
    ----------
    images : path, folder, or sequence of paths / ``(name, array)`` pairs
    board : str or BoardSpec
        ``"chessboard:9x6:0.025"`` or ``"charuco:5x7:0.04:0.02:DICT_6X6_250"``.
    flags : int, str or names
        ``cv2.calibrateCamera`` flags (see :func:`parse_flags`).
    reject_factor : float or None
        Drop views whose RMS error exceeds ``reject_factor`` × the median of
        all views (and ``reject_min_px``), then re-solve; ``None`` keeps all.
    reject_min_px : float
        Never drop a view whose error is below this, pixels.
    min_views : int
        Fewest usable views accepted.
    max_rounds : int
        Most solve–reject rounds.
    """
    if isinstance(images, str | os.PathLike) or (
        isinstance(images, Sequence) and images and not isinstance(images[0], tuple)
    ):
        images = image_files(images)
    if not images:
        raise CalibrationError("no calibration images given")
    spec = BoardDetector(board).spec
    views, rejected = detect_views(images, spec)
    if not views:
        listing = "; ".join(f"{n}: {w}" for n, w in list(rejected.items())[:8])
        raise CalibrationError(f"no {spec} found in any of the {len(rejected)} images ({listing})")
    flag_value = parse_flags(flags)
    used, outliers = list(views), []
    rounds = 0
    while rounds < max(1, max_rounds):
        rounds += 1
        _check_count(used, rejected, min_views)
        rms, K, D, rvecs, tvecs, std, errors = _solve(used, flag_value)
        if reject_factor is None:
            break
        med = float(np.median(errors))
        limit = max(reject_factor * med, reject_min_px)
        bad = errors > limit
        if not bad.any() or len(used) - int(bad.sum()) < min_views:
            break
        for v, e in zip(used, errors):
            if e > limit:
                rejected[v.name] = (
                    f"outlier view: RMS error {e:.3f} px > {limit:.3f} px ({reject_factor:g} x median)"
                )
                outliers.append(v)
        used = [v for v, b in zip(used, bad) if not b]
    model = "rational_polynomial" if D.size == 8 else "plumb_bob"
    if D.size not in (5, 8):
        raise CalibrationError(
            f"flags {flag_value} give {D.size} distortion terms; only 5 or 8 are supported"
        )
    camera = CameraModel(K, D, *used[0].size, model, frame_id, camera_name)
    return CalibrationResult(
        camera=camera,
        rms=float(rms),
        per_view_errors={v.name: float(e) for v, e in zip(used, errors)},
        used=[v.name for v in used],
        rejected=rejected,
        views=used,
        outlier_views=outliers,
        extrinsics=[make_transform(cv2.Rodrigues(r)[0], t) for r, t in zip(rvecs, tvecs)],
        std_intrinsics=np.asarray(std, dtype=np.float64).ravel(),
        board=spec,
        flags=flag_value,
        rounds=rounds,
    )


def _check_count(used: list[BoardView], rejected: dict[str, str], min_views: int) -> None:
    if len(used) >= min_views:
        return
    why = "; ".join(f"{n}: {w}" for n, w in rejected.items()) or "none rejected"
    raise CalibrationError(
        f"only {len(used)} usable view(s) ({', '.join(v.name for v in used)}), need at least {min_views}; "
        f"rejected: {why}"
    )


def _solve(views: list[BoardView], flags: int):
    obj = [v.object_points.astype(np.float32) for v in views]
    img = [v.image_points.astype(np.float32).reshape(-1, 1, 2) for v in views]
    try:
        rms, K, D, rvecs, tvecs, std, _, errors = cv2.calibrateCameraExtended(
            obj, img, views[0].size, np.eye(3), None, flags=flags
        )
    except cv2.error as exc:
        names = ", ".join(v.name for v in views)
        raise CalibrationError(f"cv2.calibrateCamera failed on views {names}: {exc.err}") from None
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise CalibrationError("calibration diverged (non-finite or negative focal length); add varied views")
    return rms, K, D.ravel(), rvecs, tvecs, std, np.asarray(errors, dtype=np.float64).ravel()


def coverage(views: Sequence[BoardView], size: tuple[int, int], grid: tuple[int, int] = (8, 6)) -> float:
    """Fraction of the cells of a ``grid`` (columns, rows) over the image that hold a corner.

    Good calibrations cover the edges and corners of the image, where
    distortion is largest; ROS's calibrator asks for the same.
    """
    gx, gy = grid
    hit = np.zeros((gy, gx), bool)
    for v in views:
        p = v.image_points
        i = np.clip((p[:, 0] / size[0] * gx).astype(int), 0, gx - 1)
        j = np.clip((p[:, 1] / size[1] * gy).astype(int), 0, gy - 1)
        hit[j, i] = True
    return float(hit.mean())
