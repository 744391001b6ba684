name: fenced_floor
description: >
  A 7.6 m x 5 m hall whose floor is inspected, with a pen fenced off in its east half: four 0.1 m thick,
  1.2 m high fence panels enclose 2.0 m x 2.0 m of floor with no gap, and the goal lies inside. The tip
  cannot slide into the pen from the start in the west half, whatever the vehicle does: the planner refuses
  the goal before searching, naming the fence panels (sealed goal, docs/planner.md).
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0, inspection: true}
  - {name: wall_north, type: box, size: [8.0, 0.2, 2.5], position: [0.0, 2.6, 1.25]}
  - {name: wall_south, type: box, size: [8.0, 0.2, 2.5], position: [0.0, -2.6, 1.25]}
  - {name: wall_west, type: box, size: [0.2, 5.0, 2.5], position: [-3.9, 0.0, 1.25]}
  - {name: wall_east, type: box, size: [0.2, 5.0, 2.5], position: [3.9, 0.0, 1.25]}
  # The pen: its inside spans x 1.0 .. 3.0, y -1.0 .. 1.0; the panels overlap at the corners.
  - {name: fence_west, type: box, size: [0.1, 2.2, 1.2], position: [0.95, 0.0, 0.6]}
  - {name: fence_east, type: box, size: [0.1, 2.2, 1.2], position: [3.05, 0.0, 0.6]}
  - {name: fence_north, type: box, size: [2.2, 0.1, 1.2], position: [2.0, 1.05, 0.6]}
  - {name: fence_south, type: box, size: [2.2, 0.1, 1.2], position: [2.0, -1.05, 0.6]}
  - {name: crate, type: box, size: [0.8, 0.6, 0.7], position: [-1.6, 1.5, 0.35]}
task:
  pointing: false
  region: {min: [-3.6, -2.3], max: [3.6, 2.3]}     # floor x, y [m]
  workspace: {min: [-3.7, -2.4, -0.05], max: [3.7, 2.4, 0.1]}
  limits:
    velocity: [0.6, 0.6]
    acceleration: [1.0, 1.0]
    jerk: [4.0, 4.0]
    snap: [20.0, 20.0]
initial_state:
  tip: [-2.5, 0.0, 0.0]
  base_yaw: 0.0
goal: [2.2, 0.0, 0.0]
