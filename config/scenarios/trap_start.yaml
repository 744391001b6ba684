name: trap_start
description: >
  The robot starts deep inside a U-shaped trap and must reach a point behind the U's closed end: three
  1.2 m high walls (1.6 m deep, 1.5 m wide inside) opening towards the west, in a 7 m x 5 m room whose floor
  is inspected. The straight line to the goal runs through the closed end; the robot must back out of the
  U and go around it.
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0, inspection: true}
  - {name: wall_north, type: box, size: [7.4, 0.2, 2.5], position: [0.0, 2.6, 1.25]}
  - {name: wall_south, type: box, size: [7.4, 0.2, 2.5], position: [0.0, -2.6, 1.25]}
  - {name: wall_west, type: box, size: [0.2, 5.0, 2.5], position: [-3.6, 0.0, 1.25]}
  - {name: wall_east, type: box, size: [0.2, 5.0, 2.5], position: [3.6, 0.0, 1.25]}
  - {name: u_bottom, type: box, size: [0.1, 1.6, 1.2], position: [0.9, 0.0, 0.6]}
  - {name: u_north, type: box, size: [1.6, 0.1, 1.2], position: [0.15, 0.8, 0.6]}
  - {name: u_south, type: box, size: [1.6, 0.1, 1.2], position: [0.15, -0.8, 0.6]}
task:
  pointing: false
  region: {min: [-3.3, -2.3], max: [3.3, 2.3]}
  workspace: {min: [-3.4, -2.4, -0.05], max: [3.4, 2.4, 0.1]}
  limits:
    velocity: [0.6, 0.6]
    acceleration: [1.0, 1.0]
    jerk: [4.0, 4.0]
    snap: [20.0, 20.0]
initial_state:
  tip: [0.5, 0.0, 0.0]       # inside the U, 0.35 m from its closed end
  base_yaw: 0.0
goal: [2.4, 0.0, 0.0]        # behind the closed end
