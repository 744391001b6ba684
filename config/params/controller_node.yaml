# Parameters of controller_node (node `controller`):
#   controller_node --ros-args --params-file config/params/controller_node.yaml [-p name:=value ...]
/**:
  ros__parameters:
    use_sim_time: true           # run on the simulator's /clock (required with simulator_node)
    # The control rate is the robot's controller.rate (config/robot/*.yaml), the planner's closed loop's too.
    scenario: pipe               # must be the simulator's scenario
    scenario_file: ""
    clearance: -1.0             # m: safety margin; -1 = the scenario's task.clearance (0.05 default)
    max_start_deviation: 0.05    # m: reject a reference whose first tip position is farther from the tip
    max_start_angle: 0.3         # rad: same for the first pointing axis (pointing tasks)
    continuity_tolerance: 0.002  # keep the controller state when a reference starts this close to the hold
    max_start_delay: 30.0        # s: reject a reference stamped further in the future
    state_timeout: 0.1           # s: no commands when the latest state is older
    max_state_jump: 0.05         # m: vehicle this far from the controller's reference -> re-hold
    status_rate: 10.0            # controller_status [Hz]
    feedback_period: 0.1         # s of wall clock between execute_task_trajectory feedbacks (<= 0.2: >= 5 Hz)
    rest_speed: 0.01             # canceled goal: at rest below this vehicle [m/s] and joint [rad/s] speed
    rest_tolerance: 0.005        # ... and with the tip this close to the held point [m]
    rest_timeout: 10.0           # ... or after this [s]: then the CANCELED result is sent
    contact_preload: 0.0         # m: tip reference pressed this deep into the surface (bench-physics: 0.00005 on MuJoCo)
    executor: events             # events | single_threaded | multi_threaded
