name: storage_tank
description: >
  Contact inspection of the shell of a vertical storage tank: a cylinder of radius 1.2 m and 4 m high with its
  axis along world z, standing on the floor. A ladder (0.5 m wide, standing 0.19 m off the shell) runs up the
  east side (+x) from the floor to 2.0 m, and a nozzle with its flange sticks out of the shell 0.9 rad south of
  it at 1.6 m. The tip stays on the shell with the last link normal to it; the start is on the south-west side
  at 1.2 m, the goal on the north-west side at 2.4 m: more than half-way round the tank, past the nozzle and
  over the ladder's top. The vehicle must turn with the shell (task.yaw follow) for the arm's plane to hold the
  normal.
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0}
  - {name: tank, type: cylinder, radius: 1.2, length: 4.0, position: [0.0, 0.0, 2.0], inspection: true}
  - {name: ladder, type: box, size: [0.12, 0.5, 2.0], position: [1.45, 0.0, 1.0]}
  - {name: nozzle, type: cylinder, radius: 0.08, length: 0.5, position: [1.0325, -0.8697, 1.6],
     rpy: [0.0, 1.5707963267948966, -0.7]}
  - {name: nozzle_flange, type: cylinder, radius: 0.15, length: 0.04, position: [1.2390, -1.0436, 1.6],
     rpy: [0.0, 1.5707963267948966, -0.7]}
task:
  pointing: true
  yaw: follow
  # Surface coordinates of a cylinder with its axis along +z: height from the tank's middle (2.0 m) [m], and the
  # angle about the axis from +x [rad], positive towards +y.
  region: {min: [-1.0, -2.2], max: [0.8, 2.2]}
  workspace: {min: [-1.5, -1.5, 0.9], max: [1.5, 1.5, 2.9]}
  limits:
    velocity: [0.5, 0.4]
    acceleration: [1.0, 0.8]
    jerk: [4.0, 3.2]
    snap: [20.0, 16.0]
initial_state:
  tip: [-0.155, -1.19, 1.2]      # on the shell, angle -1.7 rad
goal: [-0.155, 1.19, 2.4]        # angle +1.7 rad
