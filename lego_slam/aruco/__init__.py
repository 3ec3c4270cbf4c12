"""ArUco markers: detection with OpenCV's current API and the pose ``T_cam_m`` of each marker.

OpenCV 4.7 and later (and 5.x) dropped ``cv2.aruco.detectMarkers`` as a free
function and ``cv2.aruco.estimatePoseSingleMarkers`` altogether.  The current
way, used here, is a :class:`cv2.aruco.ArucoDetector` for the corners and
``cv2.solvePnPGeneric(..., flags=cv2.SOLVEPNP_IPPE_SQUARE)`` for the pose
(the constant by name: its integer differs between OpenCV 4 and 5).

Conventions
-----------
Corners come in OpenCV's order: top-left, top-right, bottom-right,
bottom-left as printed on the marker.  The marker frame ``m`` has its origin
at the marker centre, x to the right, y up and z out of the printed face
(towards a camera that sees it), so the corners are at
``(-s/2, s/2, 0), (s/2, s/2, 0), (s/2, -s/2, 0), (-s/2, -s/2, 0)`` for a
marker of side ``s`` metres (the simulator uses the same frame).
``T_cam_m`` (4, 4) maps marker-frame points into the camera's optical frame
(x right, y down, z forward): ``p_cam = T_cam_m @ p_m``.

The planar ambiguity
--------------------
A square seen from afar or nearly face-on looks almost the same when it is
tilted by +θ or by −θ about an axis in its plane: perspective cues are then
smaller than the corner noise.  IPPE returns both poses with their
reprojection errors; we keep the one with the smaller error and call the
pose *ambiguous* when ``error_best / error_other`` exceeds a threshold (the
two explain the corners almost equally well).  With a prior (e.g. the
pose predicted from the previous frame or from a marker map) an ambiguous
pose takes the solution whose rotation is closest to the prior's.  Even
when not ambiguous, a face-on marker's tilt is poorly observed (it moves
the corners only to second order): :attr:`MarkerPose.covariance` says how
poorly, for weighting in a marker map.

How well a single marker's tilt can be known at all is worked out in
``docs/benchmarks/aruco.md`` (:func:`.accuracy.tilt_floor`): to first order
``σ_θ = 2 σ Z² / (f s²)`` for corner noise ``σ`` px, distance ``Z``, focal
``f`` px and side ``s``; face-on, the width-to-height ratio makes it worse.

Modules: :mod:`.dictionary` (OpenCV's dictionaries by name), :mod:`.choose`
(which dictionary a camera's images show), :mod:`.detect`
(detector), :mod:`.refine` (edge-line corner refinement; :mod:`.compiled`, its
pass compiled with numba), :mod:`.edges`
(corners from every black/white edge of a decoded marker,
``refinement="edges"``), :mod:`.pose` (IPPE poses, covariance, the camera mount
from the recording's TF),
:mod:`.accuracy` (pose error against the simulator's ground truth, the tilt
floor).
"""

from .detect import REFINEMENT, MarkerDetection, MarkerDetector
from .dictionary import dictionary_names, get_dictionary
from .edges import EdgeFitConfig, refine_corners_edges
from .pose import (
    MarkerPose,
    PoseConfig,
    camera_in_marker,
    camera_mount,
    estimate_pose,
    estimate_poses,
    marker_object_points,
    poses_in_frame,
)
from .refine import refine_corners_lines

__all__ = [
    "REFINEMENT",
    "EdgeFitConfig",
    "MarkerDetection",
    "MarkerDetector",
    "MarkerPose",
    "PoseConfig",
    "camera_in_marker",
    "camera_mount",
    "dictionary_names",
    "estimate_pose",
    "estimate_poses",
    "get_dictionary",
    "marker_object_points",
    "poses_in_frame",
    "refine_corners_edges",
    "refine_corners_lines",
]
