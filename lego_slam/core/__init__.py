"""What every stage of the kit uses: errors, SE(2)/SE(3) geometry, trajectories, atomic writes, data paths.

* :mod:`lego_slam.core.errors` — the exception hierarchy (:class:`LegoSlamError` and its children).
* :mod:`lego_slam.core.geometry` — SE(2) poses ``[x, y, yaw]``, 4×4 transforms, quaternions.
* :mod:`lego_slam.core.trajectory` — :class:`Trajectory` and the TUM file format.
* :mod:`lego_slam.core.atomic` — write to a temporary sibling, then rename over the target.
* :mod:`lego_slam.core.data` — where the bundled data (and the shared reference data) lives.
"""
