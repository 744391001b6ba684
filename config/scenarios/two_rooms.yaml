name: two_rooms
description: >
  Two 4 m x 4 m rooms side by side, joined by one 1.0 m wide door in the wall between them, for a vehicle
  0.72 m across (rotor disks included). The door is off the straight line from start to goal, near the
  north wall. The floor is inspected: the tip slides on it from the west room to the east room, so the
  robot has to find the door and fly through it with the arm ahead.
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0, inspection: true}
  - {name: wall_north, type: box, size: [8.4, 0.2, 2.5], position: [0.0, 2.1, 1.25]}
  - {name: wall_south, type: box, size: [8.4, 0.2, 2.5], position: [0.0, -2.1, 1.25]}
  - {name: wall_west, type: box, size: [0.2, 4.0, 2.5], position: [-4.1, 0.0, 1.25]}
  - {name: wall_east, type: box, size: [0.2, 4.0, 2.5], position: [4.1, 0.0, 1.25]}
  # The dividing wall at x = 0, 0.2 m thick, with the door between y = 0.6 and y = 1.6.
  - {name: divider_south, type: box, size: [0.2, 2.6, 2.5], position: [0.0, -0.7, 1.25]}
  - {name: divider_north, type: box, size: [0.2, 0.4, 2.5], position: [0.0, 1.8, 1.25]}
  - {name: lintel, type: box, size: [0.2, 1.0, 0.4], position: [0.0, 1.1, 2.3]}
  - {name: table, type: box, size: [1.2, 0.7, 0.75], position: [-2.4, 1.0, 0.375]}
  - {name: cabinet, type: box, size: [0.5, 1.0, 1.8], position: [2.6, 1.4, 0.9]}
task:
  pointing: false
  region: {min: [-3.8, -1.8], max: [3.8, 1.8]}     # floor x, y [m]
  workspace: {min: [-3.9, -1.9, -0.05], max: [3.9, 1.9, 0.1]}
  limits:
    velocity: [0.6, 0.6]
    acceleration: [1.0, 1.0]
    jerk: [4.0, 4.0]
    snap: [20.0, 20.0]
initial_state:
  tip: [-2.6, -1.0, 0.0]
  base_yaw: 0.0
goal: [2.6, -1.0, 0.0]
