# A long, plain corridor: 14 m x 2 m with three door recesses, a bin, a box
# and a fire extinguisher cabinet; markers only every 0.9 m and only on some
# stretches of wall.  Few lidar features along the corridor's axis: scan
# matching slides along it unless the recesses and boxes hold it.
# Schema: data/worlds/README.md.  routes.loop drives 6 m down and back.
name: long_corridor
description: >
  14 x 2 m corridor, three door recesses (0.9 m wide, 0.3 m deep), a bin, a box,
  a low cabinet; 24 DICT_4X4_100 markers, 12 cm, 0.25 m high, 0.9 m apart on parts
  of the walls.
robot_file: robots/ev3.yaml
start: [0.6, 1.0, 0.0]
spin_at: [6.0, 1.0]
routes:
  loop:                          # down the corridor past two recesses, then back along the other side
    - [0.6, 1.0]
    - [6.2, 0.7]
    - [6.2, 1.35]
    - [0.6, 1.35]
    - [0.6, 1.0]
walls:
  - name: outline                # y = 0 side (segments 0-8), far end (9), y = 2 side (10-14), near end (15)
    closed: true
    points: [[0.0, 0.0], [3.0, 0.0], [3.0, -0.3], [3.9, -0.3], [3.9, 0.0], [9.0, 0.0], [9.0, -0.3],
             [9.9, -0.3], [9.9, 0.0], [14.0, 0.0], [14.0, 2.0], [6.5, 2.0], [6.5, 2.3], [5.6, 2.3],
             [5.6, 2.0], [0.0, 2.0]]
    height: 2.6
obstacles:
  - {name: bin, box: {center: [1.6, 0.2], size: [0.3, 0.3]}, height: 0.5}
  - {name: box, box: {center: [12.0, 1.75], size: [0.5, 0.4], yaw: 5}, height: 0.4}
  - {name: cabinet, box: {center: [8.0, 1.9], size: [0.6, 0.2]}, height: 0.7}
markers:
  dictionary: DICT_4X4_100
  size: 0.12
  height: 0.25
  rows:
    - {wall: outline, segment: 0, first_id: 0, spacing: 0.9, margin: 0.3}      # y = 0, x 0-3
    - {wall: outline, segment: 4, first_id: 10, spacing: 0.9, margin: 0.3}     # y = 0, x 3.9-9
    - {wall: outline, segment: 9, first_id: 20, spacing: 0.6, margin: 0.4}     # far end
    - {wall: outline, segment: 12, first_id: 30, spacing: 0.3, margin: 0.15}   # back of the y = 2 recess
    - {wall: outline, segment: 14, first_id: 40, spacing: 0.9, margin: 0.3}    # y = 2, x 0-5.6
    - {wall: outline, segment: 15, first_id: 50, spacing: 0.5, margin: 0.5}    # near end
