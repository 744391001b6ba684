name: maze
description: >
  A serpentine maze of corridors in an 8 m x 6 m hall whose floor is inspected: three 2.5 m high internal
  walls, 2 m apart, each leaving a 1.2 m gap at alternate ends. The tip travels from the west corridor to
  the east corridor through every gap: about 20 m of path for 6.4 m of straight-line distance.
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0, inspection: true}
  - {name: wall_north, type: box, size: [8.4, 0.2, 2.5], position: [0.0, 3.1, 1.25]}
  - {name: wall_south, type: box, size: [8.4, 0.2, 2.5], position: [0.0, -3.1, 1.25]}
  - {name: wall_west, type: box, size: [0.2, 6.0, 2.5], position: [-4.1, 0.0, 1.25]}
  - {name: wall_east, type: box, size: [0.2, 6.0, 2.5], position: [4.1, 0.0, 1.25]}
  - {name: inner_1, type: box, size: [0.15, 4.8, 2.5], position: [-2.0, -0.6, 1.25]}   # gap at the north end
  - {name: inner_2, type: box, size: [0.15, 4.8, 2.5], position: [0.0, 0.6, 1.25]}    # gap at the south end
  - {name: inner_3, type: box, size: [0.15, 4.8, 2.5], position: [2.0, -0.6, 1.25]}   # gap at the north end
task:
  pointing: false
  region: {min: [-3.8, -2.8], max: [3.8, 2.8]}
  workspace: {min: [-3.9, -2.9, -0.05], max: [3.9, 2.9, 0.1]}
  limits:
    velocity: [0.6, 0.6]
    acceleration: [1.0, 1.0]
    jerk: [4.0, 4.0]
    snap: [20.0, 20.0]
initial_state:
  tip: [-3.2, -2.2, 0.0]
  base_yaw: 0.0
goal: [3.2, -2.2, 0.0]
