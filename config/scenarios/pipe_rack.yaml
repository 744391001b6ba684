name: pipe_rack
description: >
  Contact inspection along a pipe in a pipe rack. The inspected pipe (radius 0.15 m) runs along world x at
  1.5 m; a second pipe (radius 0.12 m) runs beside it 0.6 m away, both resting on two supports; two clamps
  hold the inspected pipe from the top, and a steel beam runs overhead. The tip stays on the inspected pipe
  with the last link normal to it, so it must swing around each clamp while the vehicle keeps clear of the
  second pipe and the beam.
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0}
  - {name: pipe, type: cylinder, radius: 0.15, length: 6.0, position: [0.0, 0.0, 1.5], rpy: [0.0, 1.5707963267948966, 0.0], inspection: true}
  - {name: pipe_2, type: cylinder, radius: 0.12, length: 6.0, position: [0.0, 0.6, 1.5], rpy: [0.0, 1.5707963267948966, 0.0]}
  - {name: support_west, type: box, size: [0.2, 1.2, 0.2], position: [-2.2, 0.3, 1.25]}
  - {name: support_east, type: box, size: [0.2, 1.2, 0.2], position: [2.2, 0.3, 1.25]}
  - {name: post_west, type: box, size: [0.2, 0.2, 1.15], position: [-2.2, 0.3, 0.575]}
  - {name: post_east, type: box, size: [0.2, 0.2, 1.15], position: [2.2, 0.3, 0.575]}
  - {name: clamp_west, type: box, size: [0.08, 0.2, 0.06], position: [-0.6, 0.0, 1.68]}
  - {name: clamp_east, type: box, size: [0.08, 0.2, 0.06], position: [0.7, 0.0, 1.68]}
  - {name: beam, type: box, size: [6.0, 0.2, 0.3], position: [0.0, 0.45, 2.6]}
task:
  pointing: true
  # Surface coordinates: axial position along the pipe [m] and angle about its axis [rad], 0 at the top,
  # positive towards -y (away from the second pipe).
  region: {min: [-1.8, -1.2], max: [1.8, 1.2]}
  workspace: {min: [-1.9, -0.25, 1.3], max: [1.9, 0.25, 1.7]}
  limits:
    velocity: [0.5, 1.5]
    acceleration: [1.0, 3.0]
    jerk: [4.0, 12.0]
    snap: [20.0, 60.0]
initial_state:
  tip: [-1.4, 0.0, 1.7]          # on top of the pipe, west of both clamps
  base_yaw: 1.5707963267948966
goal: [1.4, -0.086, 1.641]        # east of both clamps, 0.55 rad from the top
