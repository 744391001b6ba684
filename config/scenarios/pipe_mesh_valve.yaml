name: pipe_mesh_valve
description: >
  The `pipe` scenario with its valve actuator as a triangle mesh (464 triangles, STL) instead of a box.
  Contact inspection of the outer surface of an industrial pipe (paper Sec. VII, scenario b). A horizontal
  pipe of radius 0.2 m (DN400) runs along world x at 1.4 m, resting on two supports. A valve actuator sits on
  top of it between the start and the goal, a smaller cable tray runs above it and a wall closes the
  space on one side. The tip must stay on the pipe with the last link normal to the surface.
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0}
  - {name: pipe, type: cylinder, radius: 0.2, length: 6.0, position: [0.0, 0.0, 1.4], rpy: [0.0, 1.5707963267948966, 0.0], inspection: true}
  - {name: support_west, type: box, size: [0.2, 0.4, 1.2], position: [-1.8, 0.0, 0.6]}
  - {name: support_east, type: box, size: [0.2, 0.4, 1.2], position: [1.8, 0.0, 0.6]}
  # the actuator of `pipe` as a triangle mesh (config/meshes/generate_valve_actuator.py): an octagonal body
  # (circumradius 0.12 m, 0.20 m high), a stem and a 0.23 m handwheel on top, 0.285 m high in all
  - {name: valve, type: mesh, file: ../meshes/valve_actuator.stl, position: [0.0, 0.0, 1.6]}
  - {name: cable_tray, type: box, size: [6.0, 0.3, 0.08], position: [0.0, 0.75, 2.35]}
  - {name: wall, type: box, size: [6.0, 0.2, 3.0], position: [0.0, -1.6, 1.5]}
task:
  pointing: true
  # Surface coordinates: axial position along the pipe [m] and angle about its axis [rad], 0 at the top,
  # positive towards -y (the wall side).
  region: {min: [-1.5, -1.1], max: [1.5, 1.1]}
  workspace: {min: [-1.6, -0.3, 1.2], max: [1.6, 0.3, 1.7]}
  limits:
    velocity: [0.5, 1.5]
    acceleration: [1.0, 3.0]
    jerk: [4.0, 12.0]
    snap: [20.0, 60.0]
initial_state:
  tip: [-1.0, 0.0, 1.6]          # on top of the pipe
  base_yaw: 1.5707963267948966   # the arm's plane across the pipe, so the last link can follow the normal
goal: [1.0, -0.11, 1.57]         # on the wall side, 34 deg from the top, past the valve
