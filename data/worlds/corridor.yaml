# A second world to show the schema: an L-shaped corridor (6 m long, 1.5 m
# wide, with a 2 m branch), larger DICT_6X6_250 markers, a radiator and a bin.
# The robot drives to the end of the branch and back (routes.loop).
name: corridor
description: L-shaped corridor, 15 cm DICT_6X6_250 markers every 0.35 m at 0.3 m height.
robot_file: robots/ev3.yaml
robot: {max_speed: 0.2}              # a more daring driver
start: [0.6, 0.75, 0.0]
spin_at: [5.25, 0.75]
routes:
  loop: [[0.6, 0.75], [5.25, 0.75], [5.25, 2.9], [5.25, 0.75], [0.6, 0.75]]
walls:
  - name: outline
    closed: true
    points: [[0.0, 0.0], [6.0, 0.0], [6.0, 3.5], [4.5, 3.5], [4.5, 1.5], [0.0, 1.5]]
    height: 2.6
obstacles:
  - {name: radiator, box: {center: [2.5, 1.42], size: [1.0, 0.12]}, height: 0.6}
  - {name: bin, box: {center: [5.8, 3.3], size: [0.3, 0.3], yaw: 15}, height: 0.5}
markers:
  dictionary: DICT_6X6_250
  size: 0.15
  height: 0.30
  rows:
    - {wall: outline, segment: 0, first_id: 100, spacing: 0.35, margin: 0.3}
    - {wall: outline, segment: 1, first_id: 120, spacing: 0.35, margin: 0.3}
    - {wall: outline, segment: 3, first_id: 140, spacing: 0.35, margin: 0.3}
    - {wall: outline, segment: 4, first_id: 160, spacing: 0.35, margin: 0.3, count: 5}
