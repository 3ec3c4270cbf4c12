"""The kit's exception hierarchy.

Every algorithm raises one of these instead of printing or exiting; the CLI
turns them into a one-line message and a non-zero exit code.
"""

from __future__ import annotations


class LegoSlamError(Exception):
    """Base class of every error the kit raises on purpose."""


class RecordingError(LegoSlamError):
    """A recording (bag, log) is missing, corrupt, or lacks what was asked for."""


class TrajectoryError(LegoSlamError):
    """A trajectory is malformed (NaN poses, unsorted stamps, too short, no overlap)."""


class WorldError(LegoSlamError):
    """A world or robot description file is invalid."""


class CalibrationError(LegoSlamError):
    """Camera or odometry calibration cannot be carried out on the given input."""


class RegistrationError(LegoSlamError):
    """Scan matching failed (too few points, degenerate geometry)."""


class MapError(LegoSlamError):
    """Occupancy-grid input or map files are invalid."""


class MarkerError(LegoSlamError):
    """ArUco detection or marker-map input is unusable (no markers, duplicate ids)."""


class PoseGraphError(LegoSlamError):
    """A pose graph, g2o file or loop-closure input is invalid."""


class ConfigError(LegoSlamError, ValueError):
    """A parameter is out of its valid range (still a ``ValueError`` for callers that catch that)."""


class OutputPathError(LegoSlamError, OSError):
    """An output path cannot be written: a folder where a file is expected, or the other way round.

    Also an :class:`OSError`, as the failed rename it replaces would have been.
    """


class InputFileError(LegoSlamError):
    """An input file is not of the kind expected: binary where text is, YAML that does not parse."""
