"""A pinhole camera with lens distortion: intrinsics, files, undistortion, projection.

:class:`CameraModel` holds what a ROS ``sensor_msgs/CameraInfo`` holds — the
intrinsic matrix ``K``, the distortion coefficients ``D`` of a named model,
the image size, the rectification ``R`` and projection ``P`` matrices — and
reads and writes the YAML file of ROS's ``camera_calibration`` package (the
file ``camera_info_manager`` loads at start-up).  It also reads OpenCV's own
``FileStorage`` YAML (``camera_matrix`` / ``distortion_coefficients``).

Frames and units: 3-D points are in the camera's *optical* frame (x right,
y down, z forward, metres); pixels are ``(u, v)`` with ``(0, 0)`` the centre
of the top-left pixel.  Distortion models: ``plumb_bob`` (k1, k2, p1, p2, k3)
and ``rational_polynomial`` (k1, k2, p1, p2, k3, k4, k5, k6), both OpenCV's
standard model.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

from ..core.atomic import write_text
from ..core.errors import CalibrationError
from ..io.types import CameraInfo

MODELS = {"plumb_bob": 5, "rational_polynomial": 8}


@dataclass
class CameraModel:
    """Intrinsics of one camera.

    Attributes
    ----------
    K : (3, 3) float64
        Intrinsic matrix ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``, pixels.
    D : (k,) float64
        Distortion coefficients of ``distortion_model`` (zeros: none).
    width, height : int
        Image size, pixels.
    distortion_model : str
        ``"plumb_bob"`` or ``"rational_polynomial"``.
    frame_id : str
        Optical frame of the camera (x right, y down, z forward).
    name : str
        ``camera_name`` in the ROS calibration file.
    R : (3, 3) float64
        Rectification rotation (identity for a monocular camera).
    P : (3, 4) float64 or None
        Projection matrix of the rectified image; ``None`` means "compute it
        with :meth:`optimal_matrix` at ``alpha = 0``" (what ROS's calibrator does).

    Examples
    --------
    >>> cam = CameraModel(np.array([[500., 0, 320], [0, 500, 240], [0, 0, 1]]), np.zeros(5), 640, 480)
    >>> cam.project(np.array([[0.1, -0.2, 2.0]]))
    array([[345., 190.]])
    >>> cam.rays(np.array([[345., 190.]]), unit=False)
    array([[ 0.05, -0.1 ,  1.  ]])
    """

    K: np.ndarray
    D: np.ndarray
    width: int
    height: int
    distortion_model: str = "plumb_bob"
    frame_id: str = "camera_color_optical_frame"
    name: str = "camera"
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    P: np.ndarray | None = None
    _maps: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.K = np.asarray(self.K, dtype=np.float64).reshape(3, 3)
        self.D = np.asarray(self.D, dtype=np.float64).ravel()
        self.R = np.asarray(self.R, dtype=np.float64).reshape(3, 3)
        if self.P is not None:
            self.P = np.asarray(self.P, dtype=np.float64).reshape(3, 4)
        self.width, self.height = int(self.width), int(self.height)
        if self.distortion_model not in MODELS:
            raise CalibrationError(
                f"distortion model {self.distortion_model!r} is not supported (use one of {sorted(MODELS)})"
            )
        if self.D.size == 0:
            self.D = np.zeros(MODELS[self.distortion_model])
        if self.K[0, 0] <= 0 or self.K[1, 1] <= 0 or not np.all(np.isfinite(self.K)):
            raise CalibrationError(
                f"camera matrix must have positive finite focal lengths, got {self.K.tolist()}"
            )
        if self.width <= 0 or self.height <= 0:
            raise CalibrationError(f"image size must be positive, got {self.width}x{self.height}")

    # --- basic quantities -------------------------------------------------
    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels (OpenCV's order)."""
        return (self.width, self.height)

    fx = property(lambda self: float(self.K[0, 0]), doc="Focal length along x, pixels.")
    fy = property(lambda self: float(self.K[1, 1]), doc="Focal length along y, pixels.")
    cx = property(lambda self: float(self.K[0, 2]), doc="Principal point x, pixels.")
    cy = property(lambda self: float(self.K[1, 2]), doc="Principal point y, pixels.")

    @property
    def projection(self) -> np.ndarray:
        """``P`` (3, 4): the stored one, else ``[K' | 0]`` with ``K'`` for ``alpha = 0``."""
        if self.P is not None:
            return self.P
        return np.hstack([self.optimal_matrix(0.0), np.zeros((3, 1))])

    def optimal_matrix(self, alpha: float = 0.0) -> np.ndarray:
        """Camera matrix of the undistorted image (``cv2.getOptimalNewCameraMatrix``).

        ``alpha = 0`` keeps only valid pixels (the image is cropped and
        zoomed), ``alpha = 1`` keeps every source pixel (black borders).
        """
        K, _ = cv2.getOptimalNewCameraMatrix(self.K, self.D, self.size, float(alpha), self.size)
        return K

    def rectified(self) -> CameraModel:
        """The camera of the rectified image: ``K = P[:, :3]``, no distortion, ``R = I``.

        Use it for images that were already undistorted (``image_rect_color``).
        """
        return CameraModel(
            self.projection[:, :3].copy(),
            np.zeros(MODELS[self.distortion_model]),
            self.width,
            self.height,
            self.distortion_model,
            self.frame_id,
            self.name,
            P=self.projection.copy(),
        )

    # --- projection -------------------------------------------------------
    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels of 3-D points with distortion.

        Parameters
        ----------
        points : (N, 3) float, metres, optical frame (``z > 0`` in front)

        Returns
        -------
        (N, 2) float64 pixels ``(u, v)``.
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), self.K, self.D)
        return uv.reshape(-1, 2)

    def normalize(self, pixels: np.ndarray) -> np.ndarray:
        """Undistorted normalised image coordinates ``(x/z, y/z)`` of pixels, (N, 2)."""
        px = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
        return cv2.undistortPoints(px, self.K, self.D, criteria=crit).reshape(-1, 2)

    def rays(self, pixels: np.ndarray, *, unit: bool = True) -> np.ndarray:
        """Back-project pixels to viewing rays in the optical frame.

        Returns (N, 3): unit vectors, or with ``unit=False`` rays scaled to ``z = 1``.
        """
        xy = self.normalize(pixels)
        r = np.hstack([xy, np.ones((len(xy), 1))])
        return r / np.linalg.norm(r, axis=1, keepdims=True) if unit else r

    def undistort_points(self, pixels: np.ndarray, alpha: float | None = None) -> np.ndarray:
        """Where pixels of the raw image land in the image of :meth:`undistort` (same ``alpha``)."""
        xy = self.normalize(pixels)
        Kn = self._new_matrix(alpha)
        return xy @ Kn[:2, :2].T + Kn[:2, 2]

    # --- images -----------------------------------------------------------
    def _new_matrix(self, alpha: float | None) -> np.ndarray:
        return self.projection[:, :3] if alpha is None else self.optimal_matrix(alpha)

    def undistort_maps(self, alpha: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cached ``cv2.initUndistortRectifyMap`` maps and the new camera matrix.

        Parameters
        ----------
        alpha : float or None
            ``None`` rectifies like ROS's ``image_proc`` (new matrix ``P[:, :3]``
            and rotation ``R``); a number in [0, 1] uses
            :meth:`optimal_matrix` with that ``alpha`` and no rotation.

        Returns
        -------
        map1, map2 : fixed-point maps for ``cv2.remap``
        K_new : (3, 3) camera matrix of the undistorted image
        """
        key = None if alpha is None else float(alpha)
        if key not in self._maps:
            Kn = self._new_matrix(alpha)
            R = self.R if alpha is None else np.eye(3)
            m1, m2 = cv2.initUndistortRectifyMap(self.K, self.D, R, Kn, self.size, cv2.CV_16SC2)
            self._maps[key] = (m1, m2, Kn)
        return self._maps[key]

    def undistort(
        self, image: np.ndarray, alpha: float | None = None, interpolation: int = cv2.INTER_LINEAR
    ) -> np.ndarray:
        """Undistorted (rectified) copy of ``image`` (H, W[, C]); see :meth:`undistort_maps`."""
        h, w = image.shape[:2]
        if (w, h) != self.size:
            raise CalibrationError(
                f"image is {w}x{h} but camera {self.name!r} is calibrated for {self.width}x{self.height}"
            )
        m1, m2, _ = self.undistort_maps(alpha)
        return cv2.remap(image, m1, m2, interpolation)

    # --- CameraInfo ---------------------------------------------------------
    @classmethod
    def from_camera_info(cls, info: CameraInfo, name: str = "camera") -> CameraModel:
        """Build from a :class:`lego_slam.io.types.CameraInfo` (e.g. ``rec.camera()``).

        An all-zero ``P`` or ``R`` (an uncalibrated driver) is replaced by the
        default; a model name the kit does not know is accepted when all its
        coefficients are zero (the RealSense driver's ``inverse_brown_conrady``
        with ``D = 0``), since that means no distortion in any model.
        """
        P = None if info.P is None or not np.any(info.P) else info.P
        model, D = info.distortion_model or "plumb_bob", np.asarray(info.D, dtype=np.float64)
        if model not in MODELS and not np.any(D):
            model, D = "plumb_bob", np.zeros(5)
        return cls(
            K=info.K,
            D=D,
            width=info.width,
            height=info.height,
            distortion_model=model,
            frame_id=info.frame_id,
            name=name,
            R=info.R if np.any(info.R) else np.eye(3),
            P=P,
        )

    def to_camera_info(
        self, stamp: float = 0.0, topic: str = "/camera/camera/color/camera_info"
    ) -> CameraInfo:
        """The equivalent :class:`lego_slam.io.types.CameraInfo` (for the bag writer)."""
        return CameraInfo(
            width=self.width,
            height=self.height,
            K=self.K.copy(),
            D=self.D.copy(),
            distortion_model=self.distortion_model,
            R=self.R.copy(),
            P=self.projection.copy(),
            frame_id=self.frame_id,
            topic=topic,
            stamp=stamp,
        )

    # --- files ------------------------------------------------------------
    def to_ros_dict(self) -> dict:
        """The contents of a ROS ``camera_calibration`` YAML file."""

        def mat(a: np.ndarray, rows: int, cols: int) -> dict:
            return {"rows": rows, "cols": cols, "data": [float(x) for x in np.ravel(a)]}

        return {
            "image_width": self.width,
            "image_height": self.height,
            "camera_name": self.name,
            "camera_matrix": mat(self.K, 3, 3),
            "distortion_model": self.distortion_model,
            "distortion_coefficients": mat(self.D, 1, self.D.size),
            "rectification_matrix": mat(self.R, 3, 3),
            "projection_matrix": mat(self.projection, 3, 4),
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the ROS ``camera_calibration`` YAML file atomically; return its path."""
        text = yaml.safe_dump(self.to_ros_dict(), sort_keys=False, default_flow_style=None)
        return write_text(path, text)

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str],
        *,
        size: tuple[int, int] | None = None,
        frame_id: str = "camera_color_optical_frame",
    ) -> CameraModel:
        """Read a ROS ``camera_calibration`` YAML or an OpenCV ``FileStorage`` file.

        Parameters
        ----------
        path : path
            ``.yaml``/``.yml``; OpenCV files are recognised by their ``%YAML:1.0`` header.
        size : (width, height), optional
            Image size for OpenCV files that do not store one.
        frame_id : str
            Optical frame to attach (neither format stores it).
        """
        path = Path(path)
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise CalibrationError(f"{path}: cannot read camera file: {exc}") from None
        if text.lstrip().startswith("%YAML:1.0") or "!!opencv-matrix" in text:
            return _load_opencv(path, size, frame_id)
        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise CalibrationError(f"{path}: not valid YAML: {exc}") from None
        if not isinstance(doc, dict) or "camera_matrix" not in doc:
            raise CalibrationError(f"{path}: not a camera calibration file (no 'camera_matrix')")
        try:
            D = _ros_matrix(doc.get("distortion_coefficients"), None)
            P = doc.get("projection_matrix")
            return cls(
                _ros_matrix(doc["camera_matrix"], (3, 3)),
                D if D is not None else [],
                int(doc["image_width"]),
                int(doc["image_height"]),
                doc.get("distortion_model", "plumb_bob"),
                frame_id,
                str(doc.get("camera_name", "camera")),
                _ros_matrix(doc.get("rectification_matrix"), (3, 3))
                if doc.get("rectification_matrix")
                else np.eye(3),
                _ros_matrix(P, (3, 4)) if P else None,
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f"{path}: malformed camera calibration file: {exc!r}") from None


def _ros_matrix(node: dict | None, shape: tuple[int, int] | None) -> np.ndarray | None:
    if node is None:
        return None
    data = np.asarray(node["data"], dtype=np.float64)
    rows, cols = int(node.get("rows", 1)), int(node.get("cols", data.size))
    if data.size != rows * cols or (shape is not None and (rows, cols) != shape):
        raise ValueError(f"matrix of {data.size} values declared {rows}x{cols}, expected {shape}")
    return data.reshape(rows, cols)


def _load_opencv(path: Path, size: tuple[int, int] | None, frame_id: str) -> CameraModel:
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        if not fs.isOpened() or fs.getNode("camera_matrix").empty():
            raise CalibrationError(f"{path}: OpenCV file without 'camera_matrix'")
        K = fs.getNode("camera_matrix").mat()
        dnode = fs.getNode("distortion_coefficients")
        D = np.zeros(5) if dnode.empty() else dnode.mat().ravel()
        w, h = fs.getNode("image_width"), fs.getNode("image_height")
        if not w.empty() and not h.empty():
            size = (int(w.real()), int(h.real()))
    finally:
        fs.release()
    if size is None:
        raise CalibrationError(f"{path}: file stores no image size; pass size=(width, height)")
    if D.size not in (4, 5, 8, 12, 14) or np.any(D[8:] != 0):
        raise CalibrationError(
            f"{path}: distortion {D.tolist()} is not supported (plumb_bob or rational_polynomial only)"
        )
    model = "rational_polynomial" if D.size > 5 else "plumb_bob"
    D = np.concatenate([D, np.zeros(5 - D.size)]) if D.size < 5 else D[: MODELS[model]]
    return CameraModel(K, D, size[0], size[1], model, frame_id, path.stem)
