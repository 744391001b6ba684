# Generated: python config/missions/generate_large_mission.py --seed 0 --targets 40 --pipes 4 (do not edit; regenerate)
scenario: ../scenarios/inspection_plant_large.yaml
order: given
on_failure: continue
transition: slide
targets:
- name: pipe_3_1
  surface: pipe_3
  coordinates: [1.196, 0.562]
  dwell: 2.0
- name: pipe_3_2
  surface: pipe_3
  coordinates: [-1.038, 0.149]
  dwell: 1.0
  arrive: lift
- name: pipe_3_3
  surface: pipe_3
  coordinates: [-0.158, -0.874]
  dwell: 3.0
- name: pipe_3_4
  surface: pipe_3
  coordinates: [-0.627, -0.328]
  dwell: 3.0
  arrive: lift
- name: pipe_3_5
  surface: pipe_3
  coordinates: [-0.537, 0.514]
  dwell: 3.0
  arrive: lift
- name: tank_1
  surface: tank
  coordinates: [-0.483, 0.03]
  dwell: 2.0
- name: tank_2
  surface: tank
  coordinates: [0.801, -0.586]
  dwell: 3.0
- name: tank_3
  surface: tank
  coordinates: [-0.119, 0.238]
  dwell: 1.0
- name: tank_4
  surface: tank
  coordinates: [-1.292, -0.153]
  dwell: 2.0
- name: tank_5
  surface: tank
  coordinates: [-1.16, 0.252]
  dwell: 1.0
- name: tank_6
  surface: tank
  coordinates: [1.145, 0.486]
  dwell: 3.0
- name: pipe_4_1
  surface: pipe_4
  coordinates: [-0.875, -0.452]
  dwell: 2.0
- name: pipe_4_2
  surface: pipe_4
  coordinates: [1.007, -0.623]
  dwell: 3.0
  arrive: lift
- name: pipe_4_3
  surface: pipe_4
  coordinates: [0.475, -0.125]
  dwell: 2.0
- name: pipe_4_4
  surface: pipe_4
  coordinates: [1.441, -0.311]
  dwell: 3.0
- name: pipe_4_5
  surface: pipe_4
  coordinates: [-0.14, -0.489]
  dwell: 3.0
- name: pipe_4_6
  surface: pipe_4
  coordinates: [-0.532, 0.041]
  dwell: 2.0
- name: pipe_4_7
  surface: pipe_4
  coordinates: [-1.204, -0.8]
  dwell: 3.0
  arrive: lift
- name: pipe_4_8
  surface: pipe_4
  coordinates: [0.623, 0.463]
  dwell: 2.0
- name: pipe_4_9
  surface: pipe_4
  coordinates: [1.157, 0.503]
  dwell: 1.0
- name: pipe_4_10
  surface: pipe_4
  coordinates: [-0.92, 0.539]
  dwell: 1.0
- name: pipe_4_11
  surface: pipe_4
  coordinates: [0.089, 0.09]
  dwell: 3.0
- name: floor_1
  surface: floor
  coordinates: [-2.711, 0.471]
  dwell: 3.0
- name: floor_2
  surface: floor
  coordinates: [-1.906, 1.157]
  dwell: 2.0
  arrive: lift
- name: floor_3
  surface: floor
  coordinates: [-2.55, -0.27]
  dwell: 2.0
- name: floor_4
  surface: floor
  coordinates: [-0.103, -1.096]
  dwell: 2.0
- name: pipe_2_1
  surface: pipe_2
  coordinates: [-1.293, 0.534]
  dwell: 2.0
- name: pipe_2_2
  surface: pipe_2
  coordinates: [-0.902, -0.475]
  dwell: 2.0
- name: pipe_2_3
  surface: pipe_2
  coordinates: [-0.411, -0.235]
  dwell: 3.0
- name: pipe_2_4
  surface: pipe_2
  coordinates: [-0.238, -0.826]
  dwell: 1.0
- name: pipe_2_5
  surface: pipe_2
  coordinates: [-0.417, 0.119]
  dwell: 2.0
- name: pipe_2_6
  surface: pipe_2
  coordinates: [0.549, -0.781]
  dwell: 3.0
  arrive: lift
- name: pipe_2_7
  surface: pipe_2
  coordinates: [-1.244, -0.059]
  dwell: 2.0
- name: pipe_2_8
  surface: pipe_2
  coordinates: [0.009, -0.015]
  dwell: 3.0
- name: pipe_1_1
  surface: pipe_1
  coordinates: [0.091, 0.105]
  dwell: 3.0
- name: pipe_1_2
  surface: pipe_1
  coordinates: [-0.371, -0.341]
  dwell: 2.0
- name: pipe_1_3
  surface: pipe_1
  coordinates: [1.145, 0.11]
  dwell: 2.0
- name: pipe_1_4
  surface: pipe_1
  coordinates: [-1.055, -0.014]
  dwell: 1.0
- name: pipe_1_5
  surface: pipe_1
  coordinates: [0.906, -0.605]
  dwell: 3.0
- name: pipe_1_6
  surface: pipe_1
  coordinates: [1.403, -0.796]
  dwell: 3.0
