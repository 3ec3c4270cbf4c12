scenario: spin
description: 380 deg turn on the spot
seed: 2
command: lego-slam simulate --scenario spin --seed 2 --out data/bags/room_spin
world: room.yaml
bag_start: 1750075200.0
duration: 19.2
path_length: 0.0025
start_pose_map:
- 2.4
- 1.8
- 0.0
T_map_odom:
- - 1.0
  - -0.0
  - 0.0
  - 2.4
- - 0.0
  - 1.0
  - 0.0
  - 1.8
- - 0.0
  - 0.0
  - 1.0
  - 0.0
- - 0.0
  - 0.0
  - 0.0
  - 1.0
'true':
  wheel_radius_left: 0.027706
  wheel_radius_right: 0.02772
  track_width: 0.128125
  ticks_per_rev: 360
  slip_std: 0.01
  gyro_bias_deg_s_start: 0.02481991249322822
  gyro_bias_deg_s_end: 0.031158887026302665
  gyro_scale_error: -0.004
  laser_mount:
  - 0.04
  - 0.0
  - 0.2
  - 0.0
  - 0.0
  - 0.0
  imu_mount:
  - -0.02
  - 0.03
  - 0.09
  - 0.0
  - 0.0
  - 0.0
  camera_mount_xyz:
  - 0.07
  - 0.0
  - 0.16
  camera_mount_rpy:
  - 0.0
  - -0.035
  - 0.0
nominal:
  wheel_radius: 0.028
  track_width: 0.125
  ticks_per_rev: 360
robot:
  wheel_radius: 0.028
  track_width: 0.125
  ticks_per_rev: 360
  left_radius_error: -0.0105
  right_radius_error: -0.01
  track_error: 0.025
  slip_std: 0.01
  slip_tau: 0.5
  max_speed: 0.15
  max_turn_rate: 0.8
  accel: 0.4
  turn_accel: 2.0
  odom_rate_hz: 30.0
  joint_rate_hz: 40.0
  stamp_jitter: 0.0015
  base_height: 0.0
  gyro_mount:
  - -0.02
  - 0.03
  - 0.09
  - 0.0
  - 0.0
  - 0.0
  gyro:
    rate_hz: 50.0
    bias_deg_s: 0.025
    bias_walk_deg_s_sqrt_s: 0.003
    noise_deg_s: 0.3
    scale_error: -0.004
    rate_resolution_deg_s: 1.0
    angle_resolution_deg: 1.0
    frame_id: imu_link
lidar:
  n_beams: 681
  angle_min: -2.08621382713
  angle_increment: 0.00613592332229
  range_min: 0.02
  range_max: 5.6
  rate_hz: 10.0
  scan_time: 0.1
  noise_abs: 0.01
  noise_rel: 0.01
  grazing_dropout_deg: 75.0
  long_range_dropout: 0.3
  random_dropout: 0.002
  mixed_pixel_prob: 0.3
  mixed_pixel_jump: 0.15
  no_return: inf
  mount:
  - 0.04
  - 0.0
  - 0.2
  - 0.0
  - 0.0
  - 0.0
  frame_id: laser
summary:
  odometry_final_position_error_m: 0.0006
  odometry_final_yaw_error_deg: 13.025
  gyro_final_yaw_error_deg: -0.751
  frames: 288
  scans: 191
camera:
  width: 640
  height: 480
  fx: 611.6
  fy: 610.9
  cx: 322.7
  cy: 237.4
  distortion:
  - 0.128
  - -0.262
  - 0.0011
  - -0.0007
  - 0.0
  fps: 6.0
  mount_xyz:
  - 0.07
  - 0.0
  - 0.16
  mount_rpy:
  - 0.0
  - -0.035
  - 0.0
  exposure_time: 0.012
  defocus_sigma: 0.5
  read_noise: 0.002
  shot_noise: 0.0006
  vignetting: 0.25
  gamma: 2.2
  jpeg_quality: 85
  supersample: 1
  wall_height: 2.5
  frame_id: camera_color_optical_frame
  link_frame_id: camera_link
camera_fps: 15.0
jpeg_quality: 70
