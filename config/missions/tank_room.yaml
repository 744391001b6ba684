# Thickness readings on a pipe and on a storage tank in the next room (config/scenarios/tank_room.yaml): two
# points on the pipe's east flank, two on the tank's west shoulder, then back to the pipe. Every flight between
# the pipe and the tank passes the partition's doorway at its north end.
# Surface coordinates: axial position along -y [m], angle about the axis [rad], 0 at the top, positive towards -x.
scenario: tank_room
order: given
on_failure: continue
transition: slide
start: {surface: pipe, coordinates: [-0.3, 0.0]}
targets:
  - {name: pipe_1, surface: pipe, coordinates: [0.3, -0.4], dwell: 2.0}
  - {name: pipe_2, surface: pipe, coordinates: [-0.4, -0.5], dwell: 2.0}
  - {name: tank_1, surface: tank, coordinates: [0.4, 0.5], dwell: 3.0}
  - {name: tank_2, surface: tank, coordinates: [-0.5, 0.3], dwell: 3.0}
return_to: {surface: pipe, coordinates: [0.0, 0.0]}
