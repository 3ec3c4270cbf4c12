"""Plotting and animation helpers.

Every function returns a matplotlib figure, animation or ipywidgets widget and
never calls ``plt.show()``; notebooks and ``lego-slam figures`` display or save
what they get.  matplotlib is imported inside the functions.

Two kinds of figure come back, and a notebook shows them differently:

* :mod:`~lego_slam.viz.grid` and :mod:`~lego_slam.viz.trajectories` build a
  plain :class:`matplotlib.figure.Figure` that pyplot does not track: it is
  shown only as a cell's last expression or with ``display(fig)`` (ending the
  line with ``;`` or assigning it hides it);
* :mod:`~lego_slam.viz.icp`, :mod:`~lego_slam.viz.camera` and
  :mod:`~lego_slam.viz.markers` draw on ``plt.subplots`` figures, which the
  inline backend shows at the end of the cell by itself: leaving one as the
  cell's last expression as well shows it twice.

Passing ``ax=`` draws into an existing figure of either kind.
"""
