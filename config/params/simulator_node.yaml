# Parameters of simulator_node (node `simulator`):
#   simulator_node --ros-args --params-file config/params/simulator_node.yaml [-p name:=value ...]
# The simulator is the clock source (/clock): it never runs on use_sim_time itself.
/**:
  ros__parameters:
    scenario: pipe               # shipped scenario (config/scenarios/NAME.yaml)
    scenario_file: ""            # any scenario YAML; overrides `scenario` when not empty
    clearance: -1.0             # m: safety margin; -1 = the scenario's task.clearance (0.05 default)
    engine: native               # native: the planner's Pinocchio plant | mujoco: the URDF and the scene in
                                 # MuJoCo, with contact (friction: robot YAML `contact`; docs/physics.md)
    contact_friction: -1.0       # mujoco: friction coefficient of the robot's contacts; -1 = the robot YAML's
    rate: 1000.0                 # integration rate [Hz]: plant step 1 ms of simulated time
    real_time_factor: 1.0        # simulated s per wall-clock s (changeable at run time); 0 with lockstep:
                                 # as fast as possible
    publish_rate: 0.0            # odom, joint_states, end_effector_pose [Hz of simulated time];
                                 # 0 = the robot's controller.rate (config/robot/*.yaml, the controller's)
    clock_rate: 0.0              # /clock [Hz of simulated time]: >= the rate of every timer on use_sim_time;
                                 # 0 = the robot's controller.rate; 1000 gives 1 ms resolution for more CPU in
                                 # every sim-time node (each /clock message is a callback there)
    lockstep: false              # true: a control period is integrated only once the controller's command
                                 # stamped with the period's state has arrived (actuator_commands_stamped)
    lockstep_timeout: 1.0        # s of wall clock: lockstep without that command -> fail-safe (logged, counted)
    command_timeout: 0.1         # s of simulated time a command is held before the fail-safe
    failsafe: hold               # hold: core TaskController holds the tip pose; hover: hover inputs
    integrator: euler            # euler (semi-implicit, the core's default) | rk4
    mass_scale: 1.0              # plant model error (the controller keeps the nominal model)
    inertia_scale: 1.0
    com_offset: [0.0, 0.0, 0.0]
    disturbance: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # constant world wrench on the vehicle [N, N m]
    # Wind and sensing errors (core/physics/disturbances.py, docs/physics.md), all off by default, seeded.
    wind_velocity: [0.0, 0.0, 0.0]   # constant wind [m/s, world]
    wind_gust_std: 0.0               # gusts: standard deviation per axis [m/s] (Ornstein-Uhlenbeck)
    wind_gust_time_constant: 1.0     # gusts: correlation time [s]
    wind_drag: 0.044                 # quadratic drag rho C_d A / 2 of the vehicle [N s^2/m^2]
    odom_position_noise: 0.0         # odom noise, standard deviation per axis: position [m]
    odom_attitude_noise: 0.0         # attitude [rad]
    odom_velocity_noise: 0.0         # body linear velocity [m/s]
    odom_angular_velocity_noise: 0.0 # body angular velocity [rad/s]
    joint_position_noise: 0.0        # joint_states noise: position [rad]
    joint_velocity_noise: 0.0        # velocity [rad/s]
    sensor_latency: 0.0              # odom and joint_states carry the state of this long ago [s, sim]
    disturbance_seed: 0              # seed of the gusts and the noise
    status_period: 1.0           # simulator_status period [s, wall]
    rtf_log_period: 10.0         # log the achieved real-time factor every [s, wall]
    executor: events             # events | single_threaded | multi_threaded
