# A short mission on two surfaces of the inspection_plant scenario (config/scenarios/inspection_plant.yaml) for
# test_ros_mission.py: from the scenario's start on low_pipe the tip slides to `low_pipe_1` and dwells, then lifts
# off, flies to the tank and approaches it at `tank_1`, dwells again (coordinates as in
# config/missions/inspection_plant.yaml).
scenario: inspection_plant
order: given
targets:
  - {name: low_pipe_1, surface: low_pipe, coordinates: [0.6, 0.0], dwell: 1.0}
  - {name: tank_1, surface: tank, coordinates: [1.0, 0.5], dwell: 1.0}
