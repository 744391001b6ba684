name: tank_room
description: >
  Two rooms of a plant under one roof (its underside at 2.6 m): a pipe (radius 0.15 m at 1.3 m, along world y)
  in the west room, a horizontal storage tank (radius 0.5 m, axis at 0.8 m, along y) in the east room, and
  between them a 0.2 m partition from the floor to the roof with one doorway at its north end (1.3 m wide,
  y 0.9 to 2.2 m, 2.0 m high). Both the pipe and the tank are inspected: a flight between them must leave the
  west room through the doorway, as the partition reaches the roof and the doorway lies 0.9 m to the north of
  every target. The vehicle's yaw stays 0 (the arm's plane is the world x-z plane, which holds both surfaces'
  normals), the last link normal to the surface it touches.
obstacles:
  - {name: pipe, type: cylinder, radius: 0.15, length: 3.6, position: [0.0, 0.0, 1.3], rpy: [1.5707963267948966, 0.0, 0.0], inspection: true}
  # tank: axial position [m] (along -y) and angle [rad] about its axis, 0 at the top, positive towards -x
  - {name: tank, type: cylinder, radius: 0.5, length: 3.0, position: [3.1, 0.0, 0.8], rpy: [1.5707963267948966, 0.0, 0.0], inspection: true, region: {min: [-1.2, -0.6], max: [1.2, 0.9]}}
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0}
  - {name: roof, type: box, size: [6.4, 5.0, 0.2], position: [1.5, 0.0, 2.7]}
  - {name: pipe_support_south, type: box, size: [0.3, 0.2, 1.15], position: [0.0, -1.9, 0.575]}
  - {name: pipe_support_north, type: box, size: [0.3, 0.2, 1.15], position: [0.0, 1.9, 0.575]}
  - {name: tank_saddle_south, type: box, size: [0.8, 0.25, 0.4], position: [3.1, -1.1, 0.2]}
  - {name: tank_saddle_north, type: box, size: [0.8, 0.25, 0.4], position: [3.1, 1.1, 0.2]}
  # the partition at x = 1.6: solid from y = -2.5 to 0.9, the doorway from 0.9 to 2.2 under a lintel at 2.0 m
  - {name: partition_south, type: box, size: [0.2, 3.4, 2.6], position: [1.6, -0.8, 1.3]}
  - {name: partition_north, type: box, size: [0.2, 0.3, 2.6], position: [1.6, 2.35, 1.3]}
  - {name: lintel, type: box, size: [0.2, 1.3, 0.6], position: [1.6, 1.55, 2.3]}
  - {name: wall_north, type: box, size: [6.4, 0.2, 2.6], position: [1.5, 2.6, 1.3]}
  - {name: wall_south, type: box, size: [6.4, 0.2, 2.6], position: [1.5, -2.6, 1.3]}
task:
  pointing: true
  # pipe (the default): axial position along -y [m] and angle about its axis [rad], 0 at the top, positive
  # towards -x
  region: {min: [-1.5, -1.0], max: [1.5, 1.0]}
  workspace: {min: [-1.4, -2.4, -0.05], max: [4.3, 2.4, 2.5]}
  limits:
    velocity: [0.5, 1.5]
    acceleration: [1.0, 3.0]
    jerk: [4.0, 12.0]
    snap: [20.0, 60.0]
initial_state:
  tip: [0.0, 0.3, 1.45]         # on top of the pipe
  base_yaw: 0.0
goal: [0.0, -0.5, 1.45]
