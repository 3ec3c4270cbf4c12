"""Range checks of command-line values: one clear :class:`~lego_slam.core.errors.ConfigError` naming the option.

The sub-commands call these before they read or write anything, so a bad
value ends in one line on stderr and exit code 2 (see :mod:`lego_slam.cli`)
with nothing written at ``--out``.

Examples
--------
>>> positive("--max-distance", 0.5)
0.5
>>> positive("--max-distance", -1.0)
Traceback (most recent call last):
...
lego_slam.core.errors.ConfigError: --max-distance must be positive, got -1
>>> at_least("--max-iterations", 0, 1)
Traceback (most recent call last):
...
lego_slam.core.errors.ConfigError: --max-iterations must be at least 1, got 0
"""

from __future__ import annotations

import math

from ..core.errors import ConfigError

__all__ = ["positive", "non_negative", "at_least"]


def positive(option: str, value: float | None, *, allow_inf: bool = True) -> float | None:
    """``value`` if it is > 0 (``+inf`` only with ``allow_inf``) or None; else raise ConfigError."""
    if value is None:
        return None
    if not value > 0 or (math.isinf(value) and not allow_inf):
        raise ConfigError(
            f"{option} must be {'positive' if allow_inf else 'a finite positive number'}, got {value:g}"
        )
    return value


def non_negative(option: str, value: float | None, *, allow_inf: bool = False) -> float | None:
    """``value`` if it is >= 0 (finite unless ``allow_inf``) or None; else raise ConfigError."""
    if value is None:
        return None
    if not value >= 0 or (math.isinf(value) and not allow_inf):
        what = "zero or positive" if allow_inf else "a finite number >= 0"
        raise ConfigError(f"{option} must be {what}, got {value:g}")
    return value


def at_least(option: str, value: int | None, minimum: int) -> int | None:
    """``value`` if it is >= ``minimum`` or None; else raise ConfigError."""
    if value is None:
        return None
    if value < minimum:
        raise ConfigError(f"{option} must be at least {minimum}, got {value}")
    return value
