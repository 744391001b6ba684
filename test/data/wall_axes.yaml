name: wall_axes
description: A vertical wall inspected, with explicit surface axes (horizontal, then up).
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0}
  - {name: wall, type: plane, normal: [-1, 0, 0], offset: -1.0, axes: [[0, 1, 0], [0, 0, 1]], inspection: true}
task:
  pointing: true
  clearance: 0.05
  region: {min: [-1.0, 0.6], max: [1.0, 1.8]}     # s1 = world y, s2 = height [m]
  workspace: {min: [0.9, -1.1, 0.5], max: [1.1, 1.1, 1.9]}
  limits:
    velocity: [0.6, 0.6]
    acceleration: [1.0, 1.0]
    jerk: [4.0, 4.0]
    snap: [20.0, 20.0]
initial_state:
  tip: [1.0, -0.5, 1.2]
  base_yaw: 0.0
goal: [1.0, 0.5, 1.4]
