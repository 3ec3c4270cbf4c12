"""The real robot: the EV3 brick program, its TCP protocol, the laptop client and ROS 2 driver.

* :mod:`.protocol` — framing and message types (also runs on the brick);
* :mod:`.auth` — the shared token file and the HMAC challenge–response (also runs on the brick);
* :mod:`.brick_server` — the brick's server loop: handshake, STATE stream, commands, watchdog;
* :mod:`.brick` — the program that runs on the EV3 (ev3dev, python-ev3dev2);
* :mod:`.sim_brick` — the same program over the kit's simulated robot, on 127.0.0.1;
* :mod:`.client` — the laptop's threaded client (limits, ramps, reconnects);
* :mod:`.convert` — STATE frames → joint states, odometry, gyro yaw;
* :mod:`.driver_node` — the ROS 2 ``lego_driver`` node (needs rclpy);
* :mod:`.record` — a recording through the driver and the simulated brick;
* :mod:`.linkproxy` — a relay that freezes, to rehearse a dropped link.

See ``docs/ev3_protocol.md`` and ``docs/robot.md``.
"""
