name: inside_corner
description: >
  Contact inspection across the inside corner of two concrete walls: the west wall (the plane x = 0, solid for
  x <= 0) and the south wall (y = 0, solid for y <= 0) meet along the vertical edge at the origin. Both are
  inspected: the tip follows their rounded profile (rounded over 1.2 m of arc at the corner, task.corner_length) with the
  last link normal to it, from the west wall to the south wall. A junction box on the west wall and a downpipe on
  the south wall stand in the way; the vehicle turns with the walls (task.yaw follow).
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0}
  - {name: west_wall, type: plane, normal: [1, 0, 0], offset: 0.0, inspection: true}
  - {name: south_wall, type: plane, normal: [0, 1, 0], offset: 0.0, inspection: true}
  - {name: junction_box, type: box, size: [0.3, 0.3, 0.3], position: [0.0, 1.4, 1.0]}
  - {name: downpipe, type: cylinder, radius: 0.06, length: 1.3, position: [1.5, 0.08, 0.65]}
task:
  pointing: true
  yaw: follow
  corner_length: 1.2
  # Surface coordinates of the corner: s1 = height [m] (along the edge, +z); s2 = arc length [m] along the
  # rounded profile, 0 in its middle (0.14 m from both walls), negative on the west wall (s2 = -0.6 - (y - 0.706)
  # there), positive on the south wall (s2 = 0.6 + (x - 0.706)).
  region: {min: [0.6, -2.4], max: [2.2, 2.4]}
  workspace: {min: [-0.1, -0.1, 0.5], max: [3.0, 3.0, 2.3]}
  limits:
    velocity: [0.5, 0.5]
    acceleration: [1.0, 1.0]
    jerk: [4.0, 4.0]
    snap: [20.0, 20.0]
initial_state:
  tip: [0.0, 2.2, 1.0]          # on the west wall
goal: [2.2, 0.0, 1.6]           # on the south wall, past the downpipe
