"""One colour per kind of estimate, the same in every notebook and figure.

A student comparing two plots should not have to re-read the legend: the
ground truth is always black, the wheel odometry always orange, and so on.
:func:`colour_of` picks the colour from a trajectory's name, so a plot that
draws ``Trajectory(name="ICP (scan-to-map)")`` gets ICP's blue without being
told.

=============  ==============  ==========================================
kind           colour          names it matches (case-insensitive)
=============  ==============  ==========================================
truth          black           truth, ground truth, reference, gmapping
odometry       orange          odometry, wheel, odom, encoder, driver
gyro           brown           gyro
icp            blue            icp, lidar, scan
slam           green           slam, pose graph, optimised, loop
camera         purple          aruco, camera, marker
=============  ==============  ==========================================
"""

from __future__ import annotations

__all__ = ["COLOURS", "colour_of", "colours_of"]

#: matplotlib colours of each kind of estimate (see the module docstring)
COLOURS: dict[str, str] = {
    "truth": "black",
    "odometry": "tab:orange",
    "gyro": "tab:brown",
    "icp": "tab:blue",
    "slam": "tab:green",
    "camera": "tab:purple",
}

# the first kind whose word appears in a name wins: "wheel + gyro" is the gyro's, "ICP + loop closure" SLAM's
_WORDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("truth", ("truth", "reference", "gmapping")),
    ("slam", ("slam", "pose graph", "pose-graph", "optimised", "optimized", "loop")),
    ("camera", ("aruco", "camera", "marker")),
    ("gyro", ("gyro",)),
    ("icp", ("icp", "lidar", "scan")),
    ("odometry", ("odometry", "wheel", "odom", "encoder", "driver")),
)


def colour_of(name: str | None, default: str | None = None) -> str | None:
    """The colour of the kind of estimate a name belongs to.

    Parameters
    ----------
    name : str or None
        A trajectory's or a method's name, e.g. ``"wheels + gyro"``.
    default : str, optional
        Returned when no kind matches (``None``: let matplotlib choose).

    Examples
    --------
    >>> colour_of("ground truth"), colour_of("ICP scan-to-map"), colour_of("wheels + gyro")
    ('black', 'tab:blue', 'tab:brown')
    >>> colour_of("something else") is None
    True
    """
    low = (name or "").lower()
    for kind, words in _WORDS:
        if any(w in low for w in words):
            return COLOURS[kind]
    return default


def colours_of(names) -> list[str | None]:
    """:func:`colour_of` for several curves of one plot; kinds drawn twice fall back to matplotlib's cycle.

    Two wheel odometries in one plot must not both be orange, so a kind's colour
    is used only when one curve has it.

    Examples
    --------
    >>> colours_of(["truth", "wheels (nominal)", "wheels (calibrated)", "ICP"])
    ['black', None, None, 'tab:blue']
    """
    kinds = [colour_of(n) for n in names]
    return [c if c is not None and kinds.count(c) == 1 else None for c in kinds]
