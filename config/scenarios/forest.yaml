# Generated: python3 config/scenarios/generators/generate_scenes.py forest --seed 7
name: forest
description: A dense forest of 19 columns (radius 0.08-0.2 m) in a 10 m x 6 m hall whose floor is inspected; any two columns stand at least 0.9 m apart surface to surface, for a vehicle 0.72 m across. Generated
  by config/scenarios/generators/generate_scenes.py forest --seed 7.
obstacles:
- {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0, inspection: true}
- {name: wall_north, type: box, size: [10.4, 0.2, 2.5], position: [0.0, 3.1, 1.25]}
- {name: wall_south, type: box, size: [10.4, 0.2, 2.5], position: [0.0, -3.1, 1.25]}
- {name: wall_west, type: box, size: [0.2, 6.0, 2.5], position: [-5.1, 0.0, 1.25]}
- {name: wall_east, type: box, size: [0.2, 6.0, 2.5], position: [5.1, 0.0, 1.25]}
- {name: column_0, type: cylinder, radius: 0.155, length: 2.5, position: [3.134, 1.072, 1.25]}
- {name: column_1, type: cylinder, radius: 0.107, length: 2.5, position: [-1.596, 1.489, 1.25]}
- {name: column_2, type: cylinder, radius: 0.136, length: 2.5, position: [-1.561, -0.87, 1.25]}
- {name: column_3, type: cylinder, radius: 0.111, length: 2.5, position: [-0.438, 0.018, 1.25]}
- {name: column_4, type: cylinder, radius: 0.155, length: 2.5, position: [3.858, -1.108, 1.25]}
- {name: column_5, type: cylinder, radius: 0.099, length: 2.5, position: [0.9, -1.825, 1.25]}
- {name: column_6, type: cylinder, radius: 0.19, length: 2.5, position: [1.011, 0.054, 1.25]}
- {name: column_7, type: cylinder, radius: 0.124, length: 2.5, position: [-3.946, 1.304, 1.25]}
- {name: column_8, type: cylinder, radius: 0.169, length: 2.5, position: [-3.212, 0.159, 1.25]}
- {name: column_9, type: cylinder, radius: 0.148, length: 2.5, position: [-2.802, -1.2, 1.25]}
- {name: column_10, type: cylinder, radius: 0.085, length: 2.5, position: [3.021, -0.13, 1.25]}
- {name: column_11, type: cylinder, radius: 0.083, length: 2.5, position: [-1.027, -1.895, 1.25]}
- {name: column_12, type: cylinder, radius: 0.131, length: 2.5, position: [0.188, 1.468, 1.25]}
- {name: column_13, type: cylinder, radius: 0.142, length: 2.5, position: [1.788, -1.072, 1.25]}
- {name: column_14, type: cylinder, radius: 0.092, length: 2.5, position: [1.822, 1.111, 1.25]}
- {name: column_15, type: cylinder, radius: 0.184, length: 2.5, position: [2.875, -1.894, 1.25]}
- {name: column_16, type: cylinder, radius: 0.095, length: 2.5, position: [-0.012, -1.015, 1.25]}
- {name: column_17, type: cylinder, radius: 0.134, length: 2.5, position: [-2.841, 1.792, 1.25]}
- {name: column_18, type: cylinder, radius: 0.096, length: 2.5, position: [-1.943, 0.316, 1.25]}
task:
  pointing: false
  region:
    min: [-4.7, -2.7]
    max: [4.7, 2.7]
  workspace:
    min: [-4.8, -2.8000000000000003, -0.05]
    max: [4.8, 2.8000000000000003, 0.1]
  limits:
    velocity: [0.6, 0.6]
    acceleration: [1.0, 1.0]
    jerk: [4.0, 4.0]
    snap: [20.0, 20.0]
initial_state:
  tip: [-4.2, -2.0, 0.0]
  base_yaw: 0.0
goal: [4.2, 2.0, 0.0]
