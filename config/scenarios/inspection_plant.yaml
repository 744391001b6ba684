name: inspection_plant
description: >
  A small process plant for contact-inspection missions, with four inspection surfaces of three kinds: the
  floor, a low pipe (radius 0.2 m at 1.2 m) and a high pipe (radius 0.15 m at 2.0 m), both running along
  world y on supports, and the upper shell of a horizontal storage tank (radius 0.5 m, axis at 0.7 m) on two
  saddles. The vehicle's yaw stays 0 (the arm's plane is the world x-z plane, which holds every surface's
  normal), the last link normal to the surface it touches. The default surface (the first) is the low pipe;
  missions name the others. Every region keeps the surface normal within about 1 rad of vertical: with the
  base level, pointing the last link horizontally needs the elbow bent the other way (joint 1 >= 0.35 rad),
  and turning to it from a downward pointing crosses the arm's singularity (manipulability bound), so a
  vertical wall cannot be reached by a flight from the other surfaces.
obstacles:
  - {name: low_pipe, type: cylinder, radius: 0.2, length: 4.0, position: [0.0, 0.0, 1.2], rpy: [1.5707963267948966, 0.0, 0.0], inspection: true}
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0, inspection: true, region: {min: [-3.0, -1.6], max: [2.5, 1.6]}}
  - {name: high_pipe, type: cylinder, radius: 0.15, length: 4.0, position: [-1.6, 0.0, 2.0], rpy: [1.5707963267948966, 0.0, 0.0], inspection: true, region: {min: [-1.5, -1.0], max: [1.5, 0.6]}}
  # tank: axial position [m] (along -y) and angle [rad] about its axis, 0 at the top, positive towards -x
  - {name: tank, type: cylinder, radius: 0.5, length: 3.2, position: [2.1, 0.0, 0.7], rpy: [1.5707963267948966, 0.0, 0.0], inspection: true, region: {min: [-1.3, -0.6], max: [1.3, 0.9]}}
  - {name: low_support_south, type: box, size: [0.3, 0.2, 1.0], position: [0.0, -1.9, 0.5]}
  - {name: low_support_north, type: box, size: [0.3, 0.2, 1.0], position: [0.0, 1.9, 0.5]}
  - {name: high_support_south, type: box, size: [0.3, 0.2, 1.85], position: [-1.6, -1.9, 0.925]}
  - {name: high_support_north, type: box, size: [0.3, 0.2, 1.85], position: [-1.6, 1.9, 0.925]}
  - {name: tank_saddle_south, type: box, size: [0.8, 0.25, 0.3], position: [2.1, -1.1, 0.15]}
  - {name: tank_saddle_north, type: box, size: [0.8, 0.25, 0.3], position: [2.1, 1.1, 0.15]}
task:
  pointing: true
  # low_pipe (the default): axial position along the pipe [m] and angle about its axis [rad], 0 at the top
  region: {min: [-1.5, -1.0], max: [1.5, 0.6]}
  workspace: {min: [-3.1, -1.7, -0.05], max: [2.9, 1.7, 2.5]}
  limits:
    velocity: [0.5, 1.5]
    acceleration: [1.0, 3.0]
    jerk: [4.0, 12.0]
    snap: [20.0, 60.0]
initial_state:
  tip: [0.0, -1.0, 1.4]         # on top of the low pipe
  base_yaw: 0.0
goal: [0.0, 1.0, 1.4]
