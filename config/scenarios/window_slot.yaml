name: window_slot
description: >
  A 6 m x 2.4 m corridor cut across by a 0.3 m thick wall with one opening at the floor: 1.1 m wide and
  0.8 m high, off the corridor's centre line. The floor is inspected, so the tip slides under the wall's
  lintel while the vehicle (0.72 m across, its top at 0.55 m at the nominal posture) passes through the
  slot. Start and goal sit on opposite sides of the corridor's centre line.
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0, inspection: true}
  - {name: wall_north, type: box, size: [6.4, 0.2, 2.5], position: [0.0, 1.3, 1.25]}
  - {name: wall_south, type: box, size: [6.4, 0.2, 2.5], position: [0.0, -1.3, 1.25]}
  - {name: wall_west, type: box, size: [0.2, 2.4, 2.5], position: [-3.1, 0.0, 1.25]}
  - {name: wall_east, type: box, size: [0.2, 2.4, 2.5], position: [3.1, 0.0, 1.25]}
  # Cross wall at x = 0 with the slot between y = -0.15 and y = 0.95, from the floor to 0.8 m.
  - {name: cross_south, type: box, size: [0.3, 1.05, 2.5], position: [0.0, -0.675, 1.25]}
  - {name: cross_north, type: box, size: [0.3, 0.25, 2.5], position: [0.0, 1.075, 1.25]}
  - {name: lintel, type: box, size: [0.3, 1.1, 1.7], position: [0.0, 0.4, 1.65]}
task:
  pointing: false
  region: {min: [-2.8, -1.0], max: [2.8, 1.0]}
  workspace: {min: [-2.9, -1.1, -0.05], max: [2.9, 1.1, 0.1]}
  limits:
    velocity: [0.6, 0.6]
    acceleration: [1.0, 1.0]
    jerk: [4.0, 4.0]
    snap: [20.0, 20.0]
initial_state:
  tip: [-2.2, -0.7, 0.0]
  base_yaw: 0.0
goal: [2.2, 0.7, 0.0]
