"""The geometry of a differential-drive robot, as odometry sees it.

:class:`DiffDriveParams` holds what converts wheel rotations into motion:
the two wheel radii, the track width (distance between the wheels' contact
points) and the encoder resolution.  Defaults are the EV3 kit's nominal
values (56 mm wheels, 360 ticks per revolution of an EV3 large motor, the
robot's 125 mm track).

YAML files understood by :meth:`DiffDriveParams.from_yaml`:

* flat: ``wheel_radius_left``, ``wheel_radius_right`` (or one ``wheel_radius``),
  ``track_width``, ``ticks_per_rev``;
* a robot file of the simulator (``data/worlds/robots/ev3.yaml``): the
  ``robot:`` section's ``wheel_radius``/``track_width``/``ticks_per_rev`` are
  the nominal values; with ``which="true"`` its ``left_radius_error``,
  ``right_radius_error`` and ``track_error`` (true = nominal · (1 + error))
  give the true geometry;
* a ``truth.yaml`` beside a simulated bag: sections ``nominal:`` and ``true:``
  (or ``truth:``), each flat as above or in the robot-file form.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import yaml

from ..core.atomic import write_text
from ..core.errors import CalibrationError

_FIELDS = ("wheel_radius_left", "wheel_radius_right", "track_width", "ticks_per_rev")


@dataclass(frozen=True)
class DiffDriveParams:
    """Wheel radii (m), track width (m) and encoder ticks per wheel revolution.

    Examples
    --------
    >>> p = DiffDriveParams()
    >>> p.wheel_radius_left, p.track_width, p.ticks_per_rev
    (0.028, 0.125, 360)
    >>> round(p.metres_per_tick * 1000, 4)
    0.4887
    """

    wheel_radius_left: float = 0.028
    wheel_radius_right: float = 0.028
    track_width: float = 0.125
    ticks_per_rev: float = 360

    def __post_init__(self) -> None:
        for name in _FIELDS:
            v = getattr(self, name)
            if not (isinstance(v, int | float | np.floating | np.integer) and np.isfinite(v) and v > 0):
                raise CalibrationError(f"robot parameter {name} must be a positive number, got {v!r}")

    @property
    def wheel_radius(self) -> float:
        """Mean wheel radius, metres."""
        return 0.5 * (self.wheel_radius_left + self.wheel_radius_right)

    @property
    def metres_per_tick(self) -> float:
        """Distance a wheel of mean radius rolls per encoder tick."""
        return 2.0 * np.pi * self.wheel_radius / self.ticks_per_rev

    def with_errors(self, left: float = 0.0, right: float = 0.0, track: float = 0.0) -> DiffDriveParams:
        """A copy with relative errors applied: ``r_left·(1 + left)``, ..., ``b·(1 + track)``."""
        return replace(
            self,
            wheel_radius_left=self.wheel_radius_left * (1 + left),
            wheel_radius_right=self.wheel_radius_right * (1 + right),
            track_width=self.track_width * (1 + track),
        )

    def relative_error(self, other: DiffDriveParams) -> dict[str, float]:
        """``(self − other)/other`` per geometric parameter (fractions)."""
        return {k: (getattr(self, k) - getattr(other, k)) / getattr(other, k) for k in _FIELDS[:3]}

    def to_dict(self) -> dict:
        return asdict(self)

    def to_yaml(self, path: str | os.PathLike[str]) -> Path:
        """Write the flat YAML form, atomically."""
        d = {k: float(v) for k, v in asdict(self).items()}
        return write_text(path, yaml.safe_dump(d, sort_keys=False))

    @classmethod
    def from_mapping(cls, m: dict, *, which: str = "nominal", source: str = "mapping") -> DiffDriveParams:
        """Build from a parsed YAML mapping (any of the forms in the module docstring)."""
        if not isinstance(m, dict):
            raise CalibrationError(
                f"{source}: expected a mapping of robot parameters, got {type(m).__name__}"
            )
        if which not in ("nominal", "true"):
            raise CalibrationError(f"{source}: which must be 'nominal' or 'true', got {which!r}")
        sections = {"nominal": ("nominal",), "true": ("true", "truth", "actual")}[which]
        for key in sections:
            if isinstance(m.get(key), dict):
                return cls.from_mapping(m[key], which="nominal", source=f"{source}[{key}]")
        if isinstance(m.get("robot"), dict):
            return cls.from_mapping(m["robot"], which=which, source=f"{source}[robot]")
        try:
            if "wheel_radius_left" in m or "wheel_radius_right" in m:
                rl, rr = float(m["wheel_radius_left"]), float(m["wheel_radius_right"])
                errs = (0.0, 0.0, 0.0)
            else:
                rl = rr = float(m["wheel_radius"])
                errs = (
                    float(m.get("left_radius_error", 0.0)),
                    float(m.get("right_radius_error", 0.0)),
                    float(m.get("track_error", 0.0)),
                )
            p = cls(rl, rr, float(m["track_width"]), float(m.get("ticks_per_rev", 360)))
        except KeyError as exc:
            raise CalibrationError(
                f"{source}: robot parameters lack {exc.args[0]!r} (need wheel_radius or "
                "wheel_radius_left/right, and track_width)"
            ) from None
        except (TypeError, ValueError) as exc:
            raise CalibrationError(f"{source}: robot parameter is not a number ({exc})") from None
        return p.with_errors(*errs) if which == "true" else p

    @classmethod
    def from_yaml(cls, path: str | os.PathLike[str], *, which: str = "nominal") -> DiffDriveParams:
        """Load from a YAML file; ``which`` picks the nominal or the true geometry.

        Raises
        ------
        CalibrationError
            Missing file, invalid YAML or missing/invalid parameters (the message names the file).
        """
        path = Path(path)
        if not path.is_file():
            raise CalibrationError(f"{path}: no such robot parameter file")
        try:
            m = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise CalibrationError(f"{path}: invalid YAML ({exc})") from None
        return cls.from_mapping(m, which=which, source=str(path))
