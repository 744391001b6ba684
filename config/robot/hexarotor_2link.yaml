# Actuation, limits, collision shapes and controller gains of the hexarotor + two-link arm.
# Kinematics and inertias are in the URDF named below (relative to this file).
urdf: hexarotor_2link.urdf
end_effector_frame: end_effector

# Six rotors in a star, all arms in the body x-y plane through the vehicle CoM.
# Rotor i sits at azimuth first_azimuth_deg + i * 360/n on a circle of radius arm_radius; its thrust
# axis is body z rotated by +/- tilt_deg (alternating) about the rotor's radial arm, which makes the
# 6x6 allocation full rank (with tilt 0 it has rank 4). Spin directions alternate (+1 = counter-clockwise
# seen from above, whose drag torque acts clockwise on the body, i.e. along -thrust axis).
rotors:
  count: 6
  arm_radius: 0.25            # m
  first_azimuth_deg: 30.0     # the arm points along +x, between two rotors
  tilt_deg: 30.0              # alternating +30, -30, ...
  first_spin: 1
  drag_coefficient: 0.0175    # m: reaction torque [N m] per newton of thrust
  f_min: 0.0                  # N: propellers only push
  f_max: 8.0                  # N per rotor (about 3 x hover)

# Joint position, velocity and effort limits come from the URDF.

# Posture the null-space objective pulls the arm towards, and the one scenarios start from.
nominal_posture: [0.7, 1.0]

# Limits of the closed-loop motion checked by the validity test.
limits:
  base_linear_velocity: 2.0     # m/s
  base_angular_velocity: 3.0    # rad/s
  tracking_error: 0.01          # m: tip error |p_E - p_E^d|
  manipulability: 0.02          # m^2: Yoshikawa's measure of the arm's tip Jacobian (l1*l2*|sin q2| here)
  joint_limit_margin: 0.0       # rad kept from each joint limit

# Collision shapes (coal) on URDF links; capsules and cylinders lie along the local z axis of their
# origin. Link 2 is split into a shortened capsule that must not touch anything and the tip sphere,
# whose contact with the inspection surface is allowed (its centre is the end-effector frame).
collision:
  - {name: body, link: base_link, type: cylinder, radius: 0.36, length: 0.08, xyz: [0, 0, 0], rpy: [0, 0, 0]}
  - {name: link1, link: arm_link_1, type: capsule, radius: 0.02, length: 0.24, xyz: [0.15, 0, 0], rpy: [0, 1.5707963267948966, 0]}
  - {name: link2, link: arm_link_2, type: capsule, radius: 0.015, length: 0.185, xyz: [0.1075, 0, 0], rpy: [0, 1.5707963267948966, 0]}
  - {name: tip, link: end_effector, type: sphere, radius: 0.015, xyz: [0, 0, 0], rpy: [0, 0, 0], tool_tip: true}
# Robot-robot pairs that must not touch (adjacent shapes are not listed on purpose).
self_collision:
  - [body, link2]
  - [body, tip]

# Contact with the scene in a physics engine (simulator_node `engine: mujoco`, docs/physics.md); the planner's
# model has none. friction: Coulomb coefficient of every robot shape (the tip on the inspection surface above
# all): 0 = frictionless sliding (the planner's assumption); engineering tables give 0.05-0.2 for a PTFE-capped
# probe on steel (bench-physics uses 0.2). torsional_friction [m]: spin friction about the contact normal. time_constant [s] and
# damping_ratio: MuJoCo's solref of the contact (softness; the time constant must be >= 2 plant steps).
contact:
  friction: 0.0
  torsional_friction: 0.0
  time_constant: 0.005
  damping_ratio: 1.0

controller:
  # Control rate [Hz]: the planner's closed loop (zero-order hold over the 1 ms plant steps) and controller_node
  # alike, so that the prediction is the execution. Its period must divide the 10 ms check period (1000, 500,
  # 200, 100 Hz ...). 1000 = the 1 kHz loop of the first Table I runs
  # (docs/results/2026-12-18-planner-table-i-1khz.md).
  rate: 200.0
  damping: 0.001                  # lambda of the damped pseudo-inverse J^T (J J^T + lambda^2 I)^-1
  task:      {kp: 100.0, kd: 20.0}      # eq. (7): K_P, K_D of the main (planner's) task
  # Secondary objectives share the task's null space by weighted least squares (weights below).
  attitude:  {kp: 25.0, kd: 10.0, weight: 1.0}   # level vehicle (roll = pitch = 0, yaw = nominal)
  posture:   {kp: 4.0, kd: 4.0, weight: 0.1}     # arm joints towards nominal_posture
  joint_limits: {gain: 2.0, activation: 0.25}    # posture: repulsion inside `activation` rad of a limit
  velocity_damping: 5.0           # damp whatever self-motion is left ...
  damping_weight: 0.01            # ... with this weight
  dynamic:   {kp: 300.0, kd: 30.0, ki: 1000.0} # Gamma_DY joint-space PID: (s + 10)^3
