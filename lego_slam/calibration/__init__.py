"""Camera calibration from chessboard and ChArUco images (report day 5).

:mod:`.boards` parses board specs and finds boards in images;
:mod:`.solve` runs ``cv2.calibrateCamera``, rejects bad views and returns a
:class:`CalibrationResult` whose ``camera`` writes the ROS calibration YAML.
"""

from .boards import BoardDetector, BoardSpec, BoardView, CharucoSpec, ChessboardSpec, parse_board
from .solve import CalibrationResult, calibrate, coverage, detect_views, image_files, parse_flags

__all__ = [
    "BoardDetector",
    "BoardSpec",
    "BoardView",
    "CalibrationResult",
    "CharucoSpec",
    "ChessboardSpec",
    "calibrate",
    "coverage",
    "detect_views",
    "image_files",
    "parse_board",
    "parse_flags",
]
