"""A simulated LEGO EV3 robot in a world file, recorded like the real one.

Submodules (import them directly; this package imports nothing heavy):

- :mod:`lego_slam.sim.world` — worlds: walls, obstacles, ArUco markers (:func:`~lego_slam.sim.world.load_world`;
  :mod:`~lego_slam.sim.worldfile` parses the YAML into the classes of :mod:`~lego_slam.sim.worldtypes`).
- :mod:`lego_slam.sim.params` — robot, gyro and lidar parameter dataclasses, robot YAML files.
- :mod:`lego_slam.sim.robot` — differential drive, wheel encoders, EV3 gyro, driver odometry.
- :mod:`lego_slam.sim.teleop` — a person driving with ``teleop_twist_keyboard``.
- :mod:`lego_slam.sim.scenarios` — the named scenarios (``loop``, ``spin``, ``short``).
- :mod:`lego_slam.sim.lidar` — Hokuyo URG ray casting with datasheet noise.
- :mod:`lego_slam.sim.camera` — RealSense D435 colour camera rendering markers.
- :mod:`lego_slam.sim.boards` — calibration-board images (``data/calibration``).
- :mod:`lego_slam.sim.visibility` — which markers the camera could see (detection ground truth).
- :mod:`lego_slam.sim.simulation` — a scenario run: true motion and every sensor stream.
- :mod:`lego_slam.sim.record` — a simulation written as a ROS 2 bag with ``truth.yaml``.
- :mod:`lego_slam.sim.geometry2d` — rays, segments and polygons.
"""
