# A short mission on the pipe scenario (config/scenarios/pipe.yaml) for test_ros_mission.py: from the scenario's
# start (-1.0, 0, 1.615) the tip slides 0.5 m along the top of the pipe to `along`, dwells, then lifts off, flies
# back and re-approaches the top at `back`, dwells again.
scenario: pipe
order: given
targets:
  - {name: along, point: [-0.5, 0.0, 1.615], dwell: 1.0}
  - {name: back, point: [-0.8, 0.0, 1.615], dwell: 1.0, arrive: lift}
