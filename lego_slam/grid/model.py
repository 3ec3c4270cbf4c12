"""The inverse sensor model of a lidar, in log-odds: hit, miss, prior, clamping, thresholds, ranges."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..core.errors import MapError


def logit(p: float) -> float:
    """``log(p / (1 - p))``: probability → log-odds."""
    return math.log(p / (1.0 - p))


@dataclass(frozen=True)
class SensorModel:
    """Inverse sensor model and thresholds (probabilities in (0, 1), ranges in metres).

    The defaults suit the kit's Hokuyo URG-04LX (range noise 1 % beyond 1 m)
    at 5 cm cells: a cell needs two net hits to count as occupied, two misses
    to count as free, and returns beyond 4 m only clear.  :meth:`sick_lms`
    suits the accurate SICK scanners of the classic CARMEN logs, where a
    single hit is trusted.

    Attributes
    ----------
    p_hit, p_miss : float
        Occupancy probability a cell is given when a beam ends in it / passes through it.
    p_prior : float
        Probability of a cell never observed (0.5: no idea).
    p_min, p_max : float
        Clamping bounds of the accumulated probability.
    occupied_thresh, free_thresh : float
        :meth:`LogOddsGrid.to_occupancy`: above ``occupied_thresh`` → 100,
        below ``free_thresh`` → 0, otherwise −1 (unknown).
    max_range : float or None
        Returns beyond this (metres) only clear free space up to it, without a
        hit (None: the scan's ``range_max``).  Lidar noise grows with range;
        4 m suits the URG-04LX at 5 cm cells (default).
    clear_range : float or None
        How far beams *without* a return (``+inf``, ``>= range_max``) clear
        free space (None: up to ``max_range``; 0: not at all).  A dropout on a
        dark or grazing wall also reads "no return", so clearing far erases
        real walls: the default is 0.5 m (in the simulated room, clearing 2 m drops
        the free-space IoU from 0.99 to 0.85, clearing up to ``max_range`` to 0.49;
        see notebook 06).
    """

    p_hit: float = 0.7
    p_miss: float = 0.4
    p_prior: float = 0.5
    p_min: float = 0.12
    p_max: float = 0.97
    occupied_thresh: float = 0.8
    free_thresh: float = 0.35
    max_range: float | None = 4.0
    clear_range: float | None = 0.5

    def __post_init__(self) -> None:
        for name in ("p_hit", "p_miss", "p_prior", "p_min", "p_max", "occupied_thresh", "free_thresh"):
            v = getattr(self, name)
            if not 0.0 < v < 1.0:
                raise MapError(f"SensorModel.{name} must lie strictly between 0 and 1, got {v}")
        if not self.p_min < self.p_prior < self.p_max:
            raise MapError("SensorModel needs p_min < p_prior < p_max")
        if not self.p_miss < self.p_prior < self.p_hit:
            raise MapError("SensorModel needs p_miss < p_prior < p_hit")
        if not self.free_thresh < self.occupied_thresh:
            raise MapError("SensorModel needs free_thresh < occupied_thresh")

    @classmethod
    def sick_lms(cls, **overrides) -> SensorModel:
        """A model for SICK LMS scanners (≈1 cm noise, 80 m): one hit is enough, no range cap."""
        params = dict(p_hit=0.9, p_miss=0.45, occupied_thresh=0.65, max_range=None, clear_range=0.5)
        params.update(overrides)
        return cls(**params)

    @property
    def l_hit(self) -> float:
        return logit(self.p_hit) - logit(self.p_prior)

    @property
    def l_miss(self) -> float:
        return logit(self.p_miss) - logit(self.p_prior)
