"""BreezySLAM / CoreSLAM ``.dat`` logs (e.g. ``exp1.dat`` of the Mines rover).

Layout, one line per scan, whitespace-separated integers (0-based fields):

=========  ===============================================================
0          timestamp, microseconds
1          not used by the kit (kept in ``metadata["field1"]``)
2, 3       left and right wheel encoder counters, ticks
4 .. 23    other rover telemetry (kept in ``metadata["telemetry"]``)
24 .. 705  682 ranges of a Hokuyo URG-04LX, millimetres, 0 = no return
706        not a range (kept in ``metadata["last_field"]``)
=========  ===============================================================

In ``exp1.dat`` every line has 707 fields and the scans come at the
URG-04LX's 10 Hz.  Many ranges are 0 (no return), most of them near the
edges of the scan, which is why the original software ignores 70 beams at
each edge; readings of a few millimetres are URG error codes (no valid
echo), masked by ``range_min = 0.02`` m.  The kit keeps all 682 beams and
records ``metadata["ignored_edge_beams"] = 70``.  ``tests/test_io_breezyslam.py``
checks these claims on the file.

Beam angles: the URG-04LX scans 240° in 682 steps; the kit puts beam 0 at
-120° and beam 681 at +120° (counter-clockwise, the ROS convention, step
240°/681).  A rough scan-matching check of scans 10 apart in ``exp1.dat``
supports the direction: the heading change it finds mostly has the sign of
(field 3 - field 2) encoder ticks with this order, and mostly not with the
reverse order.  That is, the counterclockwise beam order goes with field
2 = left and field 3 = right wheel, the assignment of the original tools;
scans alone cannot tell a mirrored world apart, so the two claims stand or
fall together.

Encoders: kept as raw counters in ``joint_states["/joint_states"]`` with
``units="ticks"`` (joints ``left_wheel_joint``, ``right_wheel_joint``); the
rover's published geometry (wheel radius 77 mm, half axle 165 mm, 2000
ticks per cycle, laser 145 mm ahead of the axle) is in ``metadata``.
Note on the tick scale: the original tools turn ticks into wheel degrees as
``ticks * 180 / 2000`` but then add (rather than average) the two wheels'
travel, which together equals 2000 ticks per wheel revolution, 0.242 mm of
travel per tick.  The laser agrees with this scale, not with half of it
(``tests/test_odometry_breezyslam.py``), so 2000 ticks per revolution (not
4000) is the reading the data supports; calibrate before relying on it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.errors import RecordingError
from ..core.geometry import transform_from_se2
from .recording import Recording
from .types import JointStateStream, ScanStream, TopicInfo

N_FIELDS = 707
FIRST_RANGE = 24
N_BEAMS = 682
DETECTION_ANGLE_DEG = 240.0
EDGE_BEAMS_IGNORED = 70
NO_DETECTION_MM = 4000  # BreezySLAM's URG04LX "distance_no_detection"
ROVER = {
    "wheel_radius_m": 0.077,
    "half_axle_m": 0.165,
    "ticks_per_cycle": 2000,
    "laser_offset_x_m": 0.145,
}


def read_breezyslam(path: str | Path) -> Recording:
    """Read a BreezySLAM ``.dat`` log into a :class:`Recording` (format ``"breezyslam"``).

    Returns
    -------
    Recording
        ``scans["/scan"]``: ranges ``(N, 682)`` float32 metres (0 kept: no
        return), stamps seconds; ``joint_states["/joint_states"]``: wheel
        counters ``(N, 2)`` in ticks.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="latin-1")
    except OSError as exc:
        raise RecordingError(f"{path.name}: cannot read ({exc.strerror})") from None
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise RecordingError(f"{path.name}: empty BreezySLAM log")
    counts = [len(ln.split()) for ln in lines]
    good = [ln for ln, n in zip(lines, counts) if n == N_FIELDS]
    bad = [i + 1 for i, n in enumerate(counts) if n != N_FIELDS]
    if not good:
        raise RecordingError(
            f"{path.name}: not a BreezySLAM log: expected {N_FIELDS} fields a line, found {sorted(set(counts))[:5]}"
        )
    try:
        a = np.loadtxt(good, dtype=np.float64, ndmin=2)
    except ValueError as exc:
        raise RecordingError(f"{path.name}: non-numeric field in a BreezySLAM log ({exc})") from None

    stamps = a[:, 0] * 1e-6
    ranges = (a[:, FIRST_RANGE : FIRST_RANGE + N_BEAMS] / 1000.0).astype(np.float32)
    half = np.radians(DETECTION_ANGLE_DEG / 2)
    angles = np.linspace(-half, half, N_BEAMS)
    scans = ScanStream(
        stamps=stamps,
        ranges=ranges,
        angles=angles,
        range_min=0.02,
        range_max=5.6,
        frame_id="laser",
        topic="/scan",
        scan_time=0.1,
        time_increment=0.1 / 1024,
    )
    scans.metadata.update(
        {
            "ignored_edge_beams": EDGE_BEAMS_IGNORED,
            "no_return_value": 0.0,
            "sensor": "Hokuyo URG-04LX",
            "laser_offset_x_m": ROVER["laser_offset_x_m"],
        }
    )
    enc = a[:, 2:4].copy()
    joints = JointStateStream(
        stamps=stamps.copy(),
        names=["left_wheel_joint", "right_wheel_joint"],
        positions=enc,
        velocities=np.full_like(enc, np.nan),
        topic="/joint_states",
        units="ticks",
    )
    rec = Recording(path=path, format="breezyslam", storage=None)
    rec.scans["/scan"] = scans
    rec.joint_states["/joint_states"] = joints
    rec.tf.source = path.name
    rec.tf.add_static("base_link", "laser", transform_from_se2([ROVER["laser_offset_x_m"], 0.0, 0.0]))
    rec.metadata.update(
        {
            "robot": dict(ROVER),
            "field1": a[:, 1].copy(),
            "telemetry": a[:, 4:FIRST_RANGE].copy(),
            "last_field": a[:, -1].copy(),
        }
    )
    t0, t1 = float(stamps.min()), float(stamps.max())
    rec.topics = [
        TopicInfo("/scan", "breezyslam/scan", len(stamps), t0, t1),
        TopicInfo("/joint_states", "breezyslam/encoders", len(stamps), t0, t1),
    ]
    if bad:
        rec.warnings.append(f"skipped {len(bad)} lines without {N_FIELDS} fields (first: line {bad[0]})")
    back = int(np.count_nonzero(np.diff(stamps) < 0))
    if back:
        rec.warnings.append(f"{back} stamps go backwards (kept in file order)")
    return rec
