# The kit's default world: a furnished 5 m x 4 m room like the one in the
# internship report, with unique ArUco markers around the perimeter at one
# height.  Schema: data/worlds/README.md (and lego_slam.sim.world).
name: room
description: >
  5 x 4 m room with a partition wall, a table (four legs), a cabinet, a bin and
  a low toolbox (below the lidar plane); 60 DICT_4X4_100 markers, 12 cm, centre
  0.25 m above the floor, 0.30 m apart.
robot_file: robots/ev3.yaml
start: [0.8, 0.8, 0.0]           # x, y, yaw (deg) of base_link in map
spin_at: [2.4, 1.8]              # where the 'spin' scenario turns on the spot
routes:
  loop:                          # waypoints of the 'loop' scenario (back to start)
    - [0.8, 0.8]
    - [4.0, 0.8]
    - [4.0, 2.2]
    - [2.5, 2.2]
    - [2.5, 3.4]
    - [0.55, 3.4]
    - [0.55, 1.3]
    - [0.8, 0.8]
walls:
  - name: outer
    closed: true
    points: [[0.0, 0.0], [5.0, 0.0], [5.0, 4.0], [0.0, 4.0]]
    height: 2.5
  - name: partition
    points: [[3.3, 4.0], [3.3, 2.8]]
    height: 1.2
obstacles:
  - name: cabinet
    box: {center: [4.6, 0.22], size: [0.7, 0.42]}
    height: 0.9
  - name: bin
    points: [[4.75, 3.6], [4.677, 3.777], [4.5, 3.85], [4.323, 3.777], [4.25, 3.6], [4.323, 3.423], [4.5, 3.35], [4.677, 3.423]]
    height: 0.4
  - {name: table_leg_1, box: {center: [0.90, 2.65], size: [0.05, 0.05]}, height: 0.72}
  - {name: table_leg_2, box: {center: [1.70, 2.65], size: [0.05, 0.05]}, height: 0.72}
  - {name: table_leg_3, box: {center: [1.70, 3.15], size: [0.05, 0.05]}, height: 0.72}
  - {name: table_leg_4, box: {center: [0.90, 3.15], size: [0.05, 0.05]}, height: 0.72}
  - name: toolbox                # 12 cm tall: below the lidar, the robot must still avoid it
    box: {center: [2.2, 0.25], size: [0.35, 0.25], yaw: 10}
    height: 0.12
markers:
  dictionary: DICT_4X4_100
  size: 0.12
  height: 0.25
  rows:                          # segment k runs from points[k] to points[k+1] of the wall
    - {wall: outer, segment: 0, first_id: 0, spacing: 0.30, margin: 0.25}    # y = 0, 16 markers
    - {wall: outer, segment: 1, first_id: 16, spacing: 0.30, margin: 0.25}   # x = 5, 12 markers
    - {wall: outer, segment: 2, first_id: 28, spacing: 0.30, margin: 0.25}   # y = 4, 16 markers
    - {wall: outer, segment: 3, first_id: 44, spacing: 0.30, margin: 0.25}   # x = 0, 12 markers
  list:
    - {id: 56, wall: partition, segment: 0, along: 0.45, facing: left}       # facing +x
    - {id: 57, wall: partition, segment: 0, along: 0.85, facing: left}
    - {id: 58, wall: partition, segment: 0, along: 0.45, facing: right}      # facing -x
    - {id: 59, wall: partition, segment: 0, along: 0.85, facing: right}
