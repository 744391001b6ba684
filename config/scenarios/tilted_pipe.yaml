name: tilted_pipe
description: >
  Contact inspection of the underside of an inclined pipe: a DN700 pipe (radius 0.35 m, 4 m long) rising
  towards +x at 50 deg from the floor (its axis 40 deg from the vertical), held by a strut from the floor below
  its middle. A clamp bracket sticks out 0.15 m on its +y side. The tip stays on the pipe with the last link
  normal to it, from low on the -y side round the underside to high on the +y side, the vehicle below the pipe
  passing the strut; the vehicle turns with the surface (task.yaw follow), whose normal is tilted everywhere.
  (The pipe's upper side faces up by 25-40 deg, where this arm at rest would be stretched to its singularity,
  so the inspected band is the lower half.)
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0}
  - {name: pipe, type: cylinder, radius: 0.35, length: 4.0, position: [0.0, 0.0, 1.8],
     rpy: [0.0, 0.6981317, 0.0], inspection: true}
  - {name: strut, type: box, size: [0.15, 0.15, 1.8], position: [0.46, 0.0, 0.9]}
  - {name: bracket, type: box, size: [0.2, 0.16, 0.2], position: [0.321, 0.42, 2.183], rpy: [0.0, 0.6981317, 0.0]}
task:
  pointing: true
  yaw: follow
  # Surface coordinates of the cylinder: axial position from its centre along the axis (0.643, 0, 0.766) [m], and
  # the angle about it [rad], 0 on the upper side (the normal (-0.766, 0, 0.643)), positive towards -y: pi is the
  # underside, so the region straddles it.
  region: {min: [-1.4, 1.3], max: [1.4, 4.98]}
  workspace: {min: [-1.5, -0.6, 0.6], max: [1.5, 0.6, 3.2]}
  limits:
    velocity: [0.5, 1.0]
    acceleration: [1.0, 2.0]
    jerk: [4.0, 8.0]
    snap: [20.0, 40.0]
initial_state:
  tip: [-0.571, -0.35, 1.104]    # axial -0.9, angle 1.6 rad (the -y side)
goal: [0.586, 0.35, 2.483]       # axial 0.9, angle 4.68 rad (the +y side)
