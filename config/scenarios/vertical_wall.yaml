name: vertical_wall
description: >
  Contact inspection of a vertical concrete wall. The wall is the plane x = 2.0 (solid beyond it); the tip
  stays on it with the last link normal to it. A cable conduit protrudes 0.15 m from the wall at 1.45 m
  height and ends 1.0 m short of the wall's north edge; a junction box sits below it. Start below the
  conduit, goal above it: the tip must go around the conduit's end.
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0}
  - {name: wall, type: plane, normal: [-1, 0, 0], offset: -2.0, inspection: true}   # solid for x >= 2.0
  - {name: conduit, type: box, size: [0.3, 4.0, 0.12], position: [2.0, -1.0, 1.45]}
  - {name: junction_box, type: box, size: [0.3, 0.3, 0.3], position: [2.0, 0.3, 1.05]}
task:
  pointing: true
  # Surface coordinates of a plane with normal n: e1 = +z projected on the plane (here: height [m]),
  # e2 = n x e1 (here: world y [m]).
  region: {min: [0.9, -2.0], max: [2.1, 2.0]}
  workspace: {min: [1.9, -2.1, 0.8], max: [2.1, 2.1, 2.2]}
  limits:
    velocity: [0.5, 0.5]
    acceleration: [1.0, 1.0]
    jerk: [4.0, 4.0]
    snap: [20.0, 20.0]
initial_state:
  tip: [2.0, -1.0, 1.1]
  base_yaw: 0.0
goal: [2.0, -1.0, 1.8]
