# Parameters of planner_node (node `planner`):
#   planner_node --ros-args --params-file config/params/planner_node.yaml [-p name:=value ...]
# Executing every plan directly: add `-r planned_trajectory:=reference_trajectory` (the controller then starts
# each successful plan at its header.stamp = publication time + execution_delay).
/**:
  ros__parameters:
    use_sim_time: true           # the simulator's /clock: state ages and plan stamps on the controller's clock
    scenario: pipe               # must be the simulator's and the controller's scenario
    scenario_file: ""
    clearance: -1.0             # m: safety margin; -1 = the scenario's task.clearance (0.05 default)
    executor: events             # of the `planner` node (state, /clock, parameters); the service has its own
    search_niceness: 10          # the search process runs this much nicer (0: as the node): the simulator and
                                 # the controller keep their CPU share while a plan is computed
    # Search (changeable at run time; a request uses the values in force when it arrives)
    time_limit: 30.0             # s of wall clock per request (the CLI's default too)
    max_iterations: 20000
    seed: 0                      # the same request from the same state gives the same plan
    flexible: global             # off | local | global: enlarge the search space with the flexible components
    shortcut_attempts: 30        # control-aware shortcutting after a success (0: none)
    shortcut_time_limit: 3.0     # s of wall clock
    goal_tolerance: 0.02         # m, used when a request's tolerance is 0
    # Output
    path_period: 0.02            # s between the poses of the response Path (predicted_path: every 10 ms)
    trajectory_period: 0.01      # s between the points of planned_trajectory (quintic Hermite in the controller)
    execution_lost_timeout: 5.0  # plan_and_execute: controller lost after this long without feedback [s, wall]
    execution_delay: 0.5         # plan time origin = node clock at publication + this [s]; 0: header.stamp 0
    state_timeout: 0.5           # s: an older current state is waited for, within the request's budget
    max_start_speed: 0.05        # m/s, rad/s: refuse to plan from a robot moving faster (largest |v| component)
    replan: false                # plan_and_execute: replan from the stopped robot when a scene change
                                 # invalidates the plan being executed
    replan_attempts: 3           # at most this many new plans per goal (with replan)
    replan_horizon: 1.0          # s: the new plan starts this long after the cancel, planned while the robot
                                 # brakes (0: planned once the robot rests)
    # Point clouds into the live scene (read at start-up; docs/ros_interfaces.md "The live planning scene")
    point_cloud_topic: ""        # sensor_msgs/PointCloud2 (frame world or base_link); empty: no cloud input
    point_cloud_reliability: reliable  # or best_effort (matches any publisher; large clouds were lost)
    point_cloud_resolution: 0.02 # m: voxel side of the cloud's OcTree (scene object `point_cloud`)
    point_cloud_max_range: 5.0   # m from the sensor's origin (0: no limit)
    point_cloud_padding: 0.03    # m: the self filter grows the robot's shapes by this
    point_cloud_max_points: 300000  # decimated above this; refused above 10 x this
    point_cloud_period: 0.5      # s of wall clock: at most one cloud per period (the latest kept)
    point_cloud_state_tolerance: 0.05  # s: a body-frame cloud needs a recorded state this close to its stamp
