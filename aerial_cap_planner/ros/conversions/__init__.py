"""Every conversion between the core's quantities (numpy, Pinocchio conventions) and ROS 2 messages.

The nodes hold no mathematics; what little there is in turning a message into a core quantity lives here:
reading a unit axis and its derivatives off an orientation and its angular velocity/acceleration, and the
reverse. Frames: `world` (fixed), `base_link` (the vehicle, Pinocchio's free-flyer frame), `end_effector`
(the tip-sphere centre).

State (simulator -> controller)
    q = [p (world), quaternion (x, y, z, w), q_arm], v = [v linear (body), omega (body), v_arm]:
    nav_msgs/Odometry carries p, the quaternion and the body twist (twist in child_frame_id = base_link,
    exactly Pinocchio's v[:6]); sensor_msgs/JointState the arm joints by name.

Actuator commands (controller -> simulator), std_msgs/Float64MultiArray
    data = [f_1 .. f_nR (rotor thrusts, N), tau_1 .. tau_n (arm joint torques, N m)]: the core's u.
    layout: ONE dimension (a flat vector, as MultiArrayLayout means it): dim[0].size = dim[0].stride = nu,
    dim[0].label = the input names joined by commas, "rotor_1,...,rotor_6,arm_joint_1,arm_joint_2";
    data_offset = 0. A receiver checks the length; an empty layout is accepted, a label naming other inputs
    is rejected.

Reference (anyone -> controller), trajectory_msgs/MultiDOFJointTrajectory in `world`
    joint_names[0] = "end_effector": per point, transforms[0] = tip position (translation) and orientation,
    velocities[0] = (p_dot, omega), accelerations[0] = (p_ddot, alpha), all in world. For a pointing task the
    orientation's x axis is the desired direction a of the last link; the controller's task then takes
    a, a_dot = omega x a, a_ddot = alpha x a + omega x (omega x a); rotations about a itself do not matter.
    Optional "base_link" joint: translation.z = vehicle height, yaw of the rotation = vehicle yaw,
    velocities.linear.z / angular.z = their rates, accelerations likewise (used only for the scenario's
    flexible components). Empty velocities / accelerations mean zero.

One module per topic: `frames` (frame names, stamps), `state` (state and actuator commands), `scene`
(robot description, obstacle markers), `reference` (reference trajectories, the controller side), `plans`
(paths, the planned reference, tree markers), `status` (diagnostics), `actions` (the service and action
messages of aerial_cap_interfaces: error codes, planning statistics). Everything is re-exported here, except
`foxglove` (the Foxglove schemas of viz_node, imported from its module: only viz_node needs foxglove-sdk) and
`live_scene` (the live planning scene's CollisionObject / Scene messages, imported from its module by
ros/scene_server.py).
"""
from aerial_cap_planner.ros.conversions.frames import (  # noqa: F401
    WORLD_FRAME,
    BASE_FRAME,
    END_EFFECTOR_FRAME,
    TIP_JOINT,
    BASE_JOINT,
    time_msg,
    duration_msg,
    seconds,
    stamp_nanoseconds,
    clock_msg,
    vector3_msg,
)
from aerial_cap_planner.ros.conversions.state import (  # noqa: F401
    quaternion_msg,
    rotation_quaternion,
    odometry_msg,
    joint_state_msg,
    pose_stamped_msg,
    wrench_stamped_msg,
    state_from_msgs,
    input_names,
    actuator_label,
    actuator_command_msg,
    actuator_command_from_msg,
    actuator_command_stamped_msg,
    actuator_command_from_stamped_msg,
)
from aerial_cap_planner.ros.conversions.scene import (  # noqa: F401
    OBSTACLE_COLOR,
    INSPECTION_COLOR,
    robot_description_msg,
    scene_markers,
)
from aerial_cap_planner.ros.conversions.reference import (  # noqa: F401
    ReferenceRejected,
    ParsedReference,
    axis_x,
    pointing_from_angular,
    angular_from_pointing,
    reference_from_msg,
)
from aerial_cap_planner.ros.conversions.status import (  # noqa: F401
    vector3_stamped_msg,
    LEVELS,
    diagnostic_status,
)
from aerial_cap_planner.ros.conversions.plans import (  # noqa: F401
    pose_position,
    path_msg,
    reference_to_msg,
    path_arrays,
    trajectory_tip_positions,
    planned_path,
    predicted_paths,
    planned_reference,
    TREE_EDGE_COLOR,
    TREE_VERTEX_COLOR,
    SOLUTION_COLOR,
    tree_markers,
    tree_from_markers,
)
from aerial_cap_planner.ros.conversions.actions import (  # noqa: F401
    ERROR_NAMES,
    error_name,
    error_code_msg,
    statistics_msg,
    statistics_values,
)
