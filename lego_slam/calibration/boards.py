"""Calibration boards: specs parsed from strings, and their detection in images.

Two kinds of board:

``chessboard:COLSxROWS:SQUARE``
    A plain chessboard; ``COLS x ROWS`` counts the *inner* corners (OpenCV's
    ``patternSize``), ``SQUARE`` is the side of a square in metres.
    Example ``chessboard:9x6:0.025``.
``charuco:SQUARES_XxSQUARES_Y:SQUARE:MARKER:DICTIONARY[:legacy]``
    A ChArUco board of ``SQUARES_X x SQUARES_Y`` squares, ``SQUARE`` and
    ``MARKER`` side lengths in metres and the ArUco dictionary of its
    markers; ``legacy`` selects the pre-4.6 OpenCV layout of boards with an
    even number of rows.  Example ``charuco:5x7:0.04:0.02:DICT_6X6_250``.

Object points are in the board frame (x along the columns, y along the
rows, z = 0 on the board, metres).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..aruco import get_dictionary
from ..core.errors import CalibrationError, MarkerError

#: Sub-pixel refinement of chessboard corners: 11x11 half-window, as OpenCV's calibration sample.
SUBPIX_WINDOW = (11, 11)
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)


@dataclass(frozen=True)
class ChessboardSpec:
    """A chessboard of ``cols x rows`` inner corners and ``square`` metres squares."""

    cols: int
    rows: int
    square: float

    kind = "chessboard"

    @property
    def n_corners(self) -> int:
        return self.cols * self.rows

    def object_points(self) -> np.ndarray:
        """(cols*rows, 3) float32 inner corners in the board frame, row by row."""
        g = np.zeros((self.rows * self.cols, 3), np.float32)
        g[:, :2] = np.mgrid[0 : self.cols, 0 : self.rows].T.reshape(-1, 2) * self.square
        return g

    def __str__(self) -> str:
        return f"chessboard:{self.cols}x{self.rows}:{self.square:g}"


@dataclass(frozen=True)
class CharucoSpec:
    """A ChArUco board of ``squares_x x squares_y`` squares."""

    squares_x: int
    squares_y: int
    square: float
    marker: float
    dictionary: str
    legacy: bool = False

    kind = "charuco"

    @property
    def n_corners(self) -> int:
        return (self.squares_x - 1) * (self.squares_y - 1)

    def board(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV board object."""
        b = cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square, self.marker, get_dictionary(self.dictionary)
        )
        b.setLegacyPattern(self.legacy)
        return b

    def __str__(self) -> str:
        tail = ":legacy" if self.legacy else ""
        return f"charuco:{self.squares_x}x{self.squares_y}:{self.square:g}:{self.marker:g}:{self.dictionary}{tail}"


BoardSpec = ChessboardSpec | CharucoSpec


def _dims(text: str, spec: str) -> tuple[int, int]:
    try:
        a, b = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise CalibrationError(f"board spec {spec!r}: size {text!r} must be two integers like 9x6") from None
    return a, b


def _length(text: str, what: str, spec: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise CalibrationError(f"board spec {spec!r}: {what} {text!r} is not a number (metres)") from None
    if not v > 0 or not np.isfinite(v):
        raise CalibrationError(f"board spec {spec!r}: {what} must be positive, got {text}")
    return v


def parse_board(spec: str | BoardSpec) -> BoardSpec:
    """Parse ``chessboard:9x6:0.025`` or ``charuco:5x7:0.04:0.02:DICT_6X6_250``.

    Examples
    --------
    >>> parse_board("chessboard:9x6:0.025")
    ChessboardSpec(cols=9, rows=6, square=0.025)
    >>> str(parse_board("charuco:5x7:0.04:0.02:DICT_6X6_250"))
    'charuco:5x7:0.04:0.02:DICT_6X6_250'
    """
    if isinstance(spec, ChessboardSpec | CharucoSpec):
        return spec
    parts = str(spec).strip().split(":")
    kind = parts[0].lower()
    if kind == "chessboard":
        if len(parts) != 3:
            raise CalibrationError(
                f"board spec {spec!r}: expected chessboard:COLSxROWS:SQUARE, e.g. chessboard:9x6:0.025"
            )
        cols, rows = _dims(parts[1], spec)
        if cols < 2 or rows < 2:
            raise CalibrationError(f"board spec {spec!r}: a chessboard needs at least 2x2 inner corners")
        return ChessboardSpec(cols, rows, _length(parts[2], "square size", spec))
    if kind == "charuco":
        if len(parts) not in (5, 6) or (len(parts) == 6 and parts[5].lower() != "legacy"):
            raise CalibrationError(
                f"board spec {spec!r}: expected charuco:SQUARES_XxSQUARES_Y:SQUARE:MARKER:DICTIONARY[:legacy], "
                "e.g. charuco:5x7:0.04:0.02:DICT_6X6_250"
            )
        sx, sy = _dims(parts[1], spec)
        if sx < 3 or sy < 3:
            raise CalibrationError(f"board spec {spec!r}: a ChArUco board needs at least 3x3 squares")
        square = _length(parts[2], "square size", spec)
        marker = _length(parts[3], "marker size", spec)
        if marker >= square:
            raise CalibrationError(
                f"board spec {spec!r}: marker size {marker} must be smaller than square {square}"
            )
        try:
            d = get_dictionary(parts[4])
        except MarkerError as exc:
            raise CalibrationError(f"board spec {spec!r}: {exc}") from None
        need = (sx * sy) // 2
        if d.bytesList.shape[0] < need:
            raise CalibrationError(
                f"board spec {spec!r}: {parts[4]} has {d.bytesList.shape[0]} markers, the board needs {need}"
            )
        name = parts[4].strip().upper()
        name = name if name.startswith("DICT_") else "DICT_" + name
        return CharucoSpec(sx, sy, square, marker, name, legacy=len(parts) == 6)
    raise CalibrationError(
        f"board spec {spec!r}: unknown board kind {parts[0]!r} (use 'chessboard' or 'charuco')"
    )


@dataclass
class BoardView:
    """The board as seen in one image.

    Attributes
    ----------
    name : str
        Image file name (or the label given with an array).
    size : (width, height)
        Image size, pixels.
    image_points : (N, 2) float32
        Detected corners, pixels.
    object_points : (N, 3) float32
        The same corners in the board frame, metres.
    ids : (N,) int32 or None
        ChArUco corner ids (``None`` for a chessboard: all corners, in order).
    """

    name: str
    size: tuple[int, int]
    image_points: np.ndarray
    object_points: np.ndarray
    ids: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.image_points)


class BoardDetector:
    """Finds one board in images: ``detect(gray, name) -> (BoardView | None, reason)``."""

    def __init__(self, spec: str | BoardSpec, *, min_corners: int = 6) -> None:
        self.spec = parse_board(spec)
        self.min_corners = int(min_corners)
        if isinstance(self.spec, CharucoSpec):
            self._board = self.spec.board()
            self._charuco = cv2.aruco.CharucoDetector(self._board)

    def detect(self, image: np.ndarray, name: str = "image") -> tuple[BoardView | None, str]:
        """Detect the board; on failure return ``(None, why)``.

        Parameters
        ----------
        image : (H, W) or (H, W, 3) uint8
        name : str
            Label carried into the view and the reasons.
        """
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
        size = (gray.shape[1], gray.shape[0])
        if isinstance(self.spec, ChessboardSpec):
            return self._chessboard(gray, name, size)
        return self._charuco_view(gray, name, size)

    def _chessboard(self, gray, name, size):
        s = self.spec
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        ok, corners = cv2.findChessboardCorners(gray, (s.cols, s.rows), flags=flags)
        if not ok:
            return None, f"no {s.cols}x{s.rows} chessboard found"
        corners = cv2.cornerSubPix(gray, corners, SUBPIX_WINDOW, (-1, -1), SUBPIX_CRITERIA)
        return BoardView(name, size, corners.reshape(-1, 2), s.object_points()), ""

    def _charuco_view(self, gray, name, size):
        cc, ci, mc, mi = self._charuco.detectBoard(gray)
        n_markers = 0 if mi is None else len(mi)
        n = 0 if ci is None else len(ci)
        if n < self.min_corners:
            why = f"{n} ChArUco corners from {n_markers} markers (need {self.min_corners})"
            return None, ("no ChArUco board found" if n_markers == 0 else why)
        if self._board.checkCharucoCornersCollinear(ci):
            return None, f"the {n} ChArUco corners found lie on one line"
        obj, img = self._board.matchImagePoints(cc, ci)
        return BoardView(name, size, img.reshape(-1, 2), obj.reshape(-1, 3), ci.ravel().astype(np.int32)), ""
