# The kit's LEGO Mindstorms EV3 robot: two EV3 large motors with 56 mm wheels,
# a Hokuyo URG-04LX on top, a RealSense D435 at the front, the EV3 gyro.
# Fields: lego_slam.sim.params.RobotParams / LidarParams and
# lego_slam.sim.camera.CameraParams.  Metres, seconds, radians (unless *_deg).
name: ev3
robot:
  wheel_radius: 0.028        # nominal: what the driver (lego_driver) uses
  track_width: 0.125         # nominal
  ticks_per_rev: 360         # EV3 large motor: 1 degree
  left_radius_error: -0.0105 # true = nominal * (1 + error): tyres squashed under the load
  right_radius_error: -0.010
  track_error: 0.025        # contact points further apart than measured
  slip_std: 0.01
  slip_tau: 0.5
  max_speed: 0.15            # teleop_twist_keyboard speed
  max_turn_rate: 0.8
  accel: 0.4
  turn_accel: 2.0
  odom_rate_hz: 30.0
  joint_rate_hz: 40.0
  stamp_jitter: 0.0015
  base_height: 0.0           # base_link on the floor under the axle centre
  gyro_mount: [-0.02, 0.03, 0.09, 0.0, 0.0, 0.0]
  gyro:
    rate_hz: 50.0              # the EV3 driver reads the gyro in its 50 Hz sensor loop
    bias_deg_s: 0.025
    bias_walk_deg_s_sqrt_s: 0.003
    noise_deg_s: 0.3
    scale_error: -0.004
    rate_resolution_deg_s: 1.0
    angle_resolution_deg: 1.0
lidar:
  n_beams: 681
  angle_min: -2.08621382713
  angle_increment: 0.00613592332229
  range_min: 0.02
  range_max: 5.6
  rate_hz: 10.0
  scan_time: 0.1
  noise_abs: 0.01            # URG-04LX datasheet: +-10 mm up to 1 m
  noise_rel: 0.01            # 1 % of the range beyond 1 m
  grazing_dropout_deg: 75.0
  long_range_dropout: 0.3
  random_dropout: 0.002
  mixed_pixel_prob: 0.3      # veiling points between two surfaces at depth edges
  mixed_pixel_jump: 0.15
  no_return: inf             # REP 117: no return within range -> +inf
  mount: [0.04, 0.0, 0.20, 0.0, 0.0, 0.0]   # scan plane 0.20 m above the floor
camera:                      # lego_slam.sim.camera.CameraParams (D435 colour, 640x480)
  mount_xyz: [0.07, 0.0, 0.16]
  mount_rpy: [0.0, -0.035, 0.0]
