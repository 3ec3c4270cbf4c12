# Three rooms in a row joined by doorways: 7.5 m x 3 m cut by two walls, each
# with a 0.9 m door, a chair and a shelf; markers on the outer walls and on
# both faces of each partition.  A scan in one room shares few points with a
# scan in the next.  Schema: data/worlds/README.md.
name: three_rooms
description: >
  Three 2.5 x 3 m rooms in a row, doorways 0.9 m wide in the partitions, a shelf,
  a chair (four legs) and a box; 45 DICT_4X4_100 markers, 12 cm, 0.25 m high.
robot_file: robots/ev3.yaml
start: [0.7, 1.5, 0.0]
spin_at: [3.75, 1.6]
routes:
  loop:                          # through both doors to the far room, round its middle, and back
    - [0.7, 1.5]
    - [6.6, 1.5]
    - [6.6, 2.3]
    - [5.6, 2.3]
    - [5.6, 1.5]
    - [0.7, 1.5]
walls:
  - name: outer
    closed: true
    points: [[0.0, 0.0], [2.5, 0.0], [5.0, 0.0], [7.5, 0.0], [7.5, 3.0], [5.0, 3.0], [2.5, 3.0], [0.0, 3.0]]
    height: 2.5
  - {name: partition_1_low, points: [[2.5, 0.0], [2.5, 1.05]], height: 2.5}
  - {name: partition_1_high, points: [[2.5, 1.95], [2.5, 3.0]], height: 2.5}
  - {name: partition_2_low, points: [[5.0, 0.0], [5.0, 1.05]], height: 2.5}
  - {name: partition_2_high, points: [[5.0, 1.95], [5.0, 3.0]], height: 2.5}
obstacles:
  - {name: shelf, box: {center: [3.75, 2.8], size: [1.2, 0.35]}, height: 1.8}
  - {name: chair_leg_1, box: {center: [1.5, 2.3], size: [0.04, 0.04]}, height: 0.45}
  - {name: chair_leg_2, box: {center: [1.9, 2.3], size: [0.04, 0.04]}, height: 0.45}
  - {name: chair_leg_3, box: {center: [1.9, 2.7], size: [0.04, 0.04]}, height: 0.45}
  - {name: chair_leg_4, box: {center: [1.5, 2.7], size: [0.04, 0.04]}, height: 0.45}
  - {name: box, box: {center: [6.9, 0.4], size: [0.5, 0.4], yaw: 20}, height: 0.5}
markers:
  dictionary: DICT_4X4_100
  size: 0.12
  height: 0.25
  rows:                          # one segment per room and wall; none behind the shelf (segment 5)
    - {wall: outer, segment: 0, first_id: 0, spacing: 0.45, margin: 0.3}      # y = 0, room 1
    - {wall: outer, segment: 1, first_id: 5, spacing: 0.45, margin: 0.3}      # y = 0, room 2
    - {wall: outer, segment: 2, first_id: 10, spacing: 0.45, margin: 0.3}     # y = 0, room 3
    - {wall: outer, segment: 3, first_id: 20, spacing: 0.45, margin: 0.3}     # x = 7.5
    - {wall: outer, segment: 4, first_id: 30, spacing: 0.45, margin: 0.3}     # y = 3, room 3
    - {wall: outer, segment: 6, first_id: 40, spacing: 0.45, margin: 0.3}     # y = 3, room 1
    - {wall: outer, segment: 7, first_id: 50, spacing: 0.45, margin: 0.3}     # x = 0
  list:
    - {id: 60, wall: partition_1_low, segment: 0, along: 0.5, facing: right}  # facing -x (room 1)
    - {id: 61, wall: partition_1_low, segment: 0, along: 0.5, facing: left}   # facing +x (room 2)
    - {id: 62, wall: partition_1_high, segment: 0, along: 0.5, facing: right}
    - {id: 63, wall: partition_1_high, segment: 0, along: 0.5, facing: left}
    - {id: 64, wall: partition_2_low, segment: 0, along: 0.5, facing: right}
    - {id: 65, wall: partition_2_low, segment: 0, along: 0.5, facing: left}
    - {id: 66, wall: partition_2_high, segment: 0, along: 0.5, facing: right}
    - {id: 67, wall: partition_2_high, segment: 0, along: 0.5, facing: left}
