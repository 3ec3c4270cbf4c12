# A cluttered lab: 6 m x 5 m with two tables (legs only in the lidar plane), a
# workbench, a rack, boxes on the floor and a low crate below the lidar;
# markers on three of the four walls.  Many small returns, much occlusion.
# Schema: data/worlds/README.md.
name: lab
description: >
  6 x 5 m lab with two tables (four legs each), a workbench, a rack, four boxes
  and a low crate (below the lidar plane); 54 DICT_4X4_100 markers, 12 cm,
  0.25 m high, on three walls.
robot_file: robots/ev3.yaml
start: [0.7, 0.7, 0.0]
spin_at: [3.0, 2.6]
routes:
  loop:                          # round table A and the boxes, between the clutter, back to the start
    - [0.7, 0.7]
    - [4.6, 0.7]
    - [4.6, 2.7]
    - [0.7, 2.7]
    - [0.7, 0.7]
walls:
  - name: outer
    closed: true
    points: [[0.0, 0.0], [6.0, 0.0], [6.0, 5.0], [0.0, 5.0]]
    height: 2.8
obstacles:
  - {name: table_a_leg_1, box: {center: [1.4, 1.3], size: [0.05, 0.05]}, height: 0.75}
  - {name: table_a_leg_2, box: {center: [2.6, 1.3], size: [0.05, 0.05]}, height: 0.75}
  - {name: table_a_leg_3, box: {center: [2.6, 2.0], size: [0.05, 0.05]}, height: 0.75}
  - {name: table_a_leg_4, box: {center: [1.4, 2.0], size: [0.05, 0.05]}, height: 0.75}
  - {name: table_b_leg_1, box: {center: [3.2, 3.2], size: [0.05, 0.05]}, height: 0.75}
  - {name: table_b_leg_2, box: {center: [4.4, 3.2], size: [0.05, 0.05]}, height: 0.75}
  - {name: table_b_leg_3, box: {center: [4.4, 3.8], size: [0.05, 0.05]}, height: 0.75}
  - {name: table_b_leg_4, box: {center: [3.2, 3.8], size: [0.05, 0.05]}, height: 0.75}
  - {name: workbench, box: {center: [5.6, 1.2], size: [0.7, 1.6]}, height: 0.9}
  - {name: rack, box: {center: [0.3, 3.8], size: [0.5, 1.4]}, height: 1.9}
  - {name: box_1, box: {center: [3.4, 1.6], size: [0.5, 0.4], yaw: 15}, height: 0.4}
  - {name: box_2, box: {center: [1.2, 4.55], size: [0.4, 0.4]}, height: 0.5}
  - {name: box_3, box: {center: [3.7, 2.3], size: [0.35, 0.3], yaw: -25}, height: 0.35}
  - {name: box_4, box: {center: [5.6, 3.5], size: [0.4, 0.5], yaw: 10}, height: 0.6}
  - {name: crate, box: {center: [2.9, 4.65], size: [0.4, 0.3]}, height: 0.1}
markers:
  dictionary: DICT_4X4_100
  size: 0.12
  height: 0.25
  rows:                          # the x = 0 wall has the rack against it: no markers there
    - {wall: outer, segment: 0, first_id: 0, spacing: 0.30, margin: 0.25}    # y = 0
    - {wall: outer, segment: 1, first_id: 20, spacing: 0.30, margin: 0.25}   # x = 6
    - {wall: outer, segment: 2, first_id: 40, spacing: 0.30, margin: 0.25}   # y = 5
