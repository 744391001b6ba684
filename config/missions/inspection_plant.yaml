# Ultrasonic thickness readings on the inspection_plant scene (config/scenarios/inspection_plant.yaml): 14 points
# on its four surfaces, the tip held in contact for each reading. Points on one surface follow each other by sliding
# (the tip stays in contact) unless `arrive: lift`; between surfaces the tip always lifts, flies and re-approaches.
# The order below is the order the points were listed in (surface after surface, as a survey sheet lists them);
# `aerial-cap mission --order optimize` plans the tour in the order the TSP finds instead.
# Surface coordinates: pipes and tank (axial position along -y [m], angle about the axis [rad], 0 at the top,
# positive towards -x); floor (world x, y [m]).
scenario: inspection_plant
order: given
on_failure: continue
transition: slide
targets:
  - {name: low_pipe_1, surface: low_pipe, coordinates: [0.6, 0.0], dwell: 2.0}
  - {name: low_pipe_2, surface: low_pipe, coordinates: [0.0, -0.5], dwell: 2.0}
  - {name: low_pipe_3, surface: low_pipe, coordinates: [-0.9, 0.3], dwell: 2.0}
  - {name: tank_1, surface: tank, coordinates: [1.0, 0.5], dwell: 3.0}
  - {name: tank_2, surface: tank, coordinates: [0.2, 0.0], dwell: 3.0}
  - {name: tank_3, surface: tank, coordinates: [-0.9, 0.7], dwell: 3.0}
  - {name: floor_1, surface: floor, point: [0.9, -1.0, 0.0], dwell: 2.0}
  - {name: floor_2, surface: floor, point: [-0.8, 0.9, 0.0], dwell: 2.0, arrive: lift}
  - {name: floor_3, surface: floor, point: [-2.6, -1.0, 0.0], dwell: 2.0}
  - {name: floor_4, surface: floor, point: [-2.5, 1.0, 0.0], dwell: 2.0}
  - {name: high_pipe_1, surface: high_pipe, coordinates: [0.8, 0.0], dwell: 2.0}
  - {name: high_pipe_2, surface: high_pipe, coordinates: [-0.5, -0.4], dwell: 2.0}
  - {name: high_pipe_3, surface: high_pipe, coordinates: [-1.2, 0.2], dwell: 2.0, arrive: lift}
  - {name: low_pipe_4, surface: low_pipe, coordinates: [1.2, -0.6], dwell: 2.0}
