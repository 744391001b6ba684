"""The nodes' parameters, declared once (core/parameters.py): dataclass fields with default, unit, help and check.

Plain Python (no rclpy), so that the `aerial-cap` commands can build options from them and the tests can compare
them with config/params/*.yaml. The nodes declare them through node_runtime.declare_parameters; a node's search,
plant and model-error parameters are the core's own declarations (PlannerConfig, ShortcutConfig,
SimulationConfig, ModelError) under the names the node gives them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from aerial_cap_planner.core.model.robot import ModelError
from aerial_cap_planner.core.physics import ENGINES
from aerial_cap_planner.core.physics.disturbances import DisturbanceConfig
from aerial_cap_planner.core.parameters import (
    Check,
    at_least,
    declared,
    non_negative,
    one_of,
    param,
    positive,
    within,
)
from aerial_cap_planner.core.planning.planner import PlannerConfig
from aerial_cap_planner.core.planning.shortcut import ShortcutConfig
from aerial_cap_planner.core.simulation.simulator import SimulationConfig

EXECUTORS = ("events", "single_threaded", "multi_threaded")
FAILSAFES = ("hold", "hover")


@dataclass(frozen=True)
class ScenarioParameters:
    """The parameters every node of the package has: its scenario and the executor of its executable."""

    scenario: str = field(default="pipe", metadata=param(help="shipped scenario name (config/scenarios/NAME.yaml)"))
    scenario_file: str = field(default="", metadata=param(
        help="path of a scenario YAML file; overrides `scenario` when not empty"))
    executor: str = field(default="events", metadata=param(
        help="executor of the executable's main (events = rclpy's EventsExecutor)", check=one_of(*EXECUTORS)))
    clearance: float = field(default=-1.0, metadata=param(
        unit="m", help="safety margin every robot shape keeps from the obstacles (the CLI's --clearance); "
                       "-1: the scenario's task.clearance (0.05 when it gives none)",
        check=Check(lambda v: v == -1.0 or v >= 0.0, ">= 0, or -1 for the scenario's")))


# ---------------------------------------------------------------------------- simulator_node
@dataclass(frozen=True)
class SimulatorNodeSettings:
    """The simulator node's own parameters; the plant's model error and integrator are ModelError's and
    SimulationConfig's."""

    rate: float = field(default=1000.0, metadata=param(
        unit="Hz", help="integration rate (plant step 1/rate of simulated time)", check=positive))
    real_time_factor: float = field(default=1.0, metadata=param(
        help="simulated seconds per wall-clock second (0 with lockstep: as fast as possible)", check=non_negative))
    publish_rate: float = field(default=0.0, metadata=param(
        unit="Hz, sim", help="odom, joint_states, end_effector_pose rate (<= rate); 0 = the robot's controller.rate",
        check=non_negative))
    clock_rate: float = field(default=0.0, metadata=param(
        unit="Hz, simulated time", help="/clock rate (<= rate); at least the rate of any timer on use_sim_time; "
                                        "0 = the robot's controller.rate", check=non_negative))
    command_timeout: float = field(default=0.1, metadata=param(
        unit="s, sim", help="a command is held this long, then fail-safe", check=positive))
    failsafe: str = field(default="hold", metadata=param(
        help="stale-command behaviour: hold (tip pose) or hover", check=one_of(*FAILSAFES)))
    status_period: float = field(default=1.0, metadata=param(
        unit="s, wall", help="simulator_status period", check=positive))
    rtf_log_period: float = field(default=10.0, metadata=param(
        unit="s, wall", help="log the achieved real-time factor every"))
    lockstep: bool = field(default=False, metadata=param(
        help="advance one control period only on the controller's command stamped with the period's state "
             "(actuator_commands_stamped)"))
    lockstep_timeout: float = field(default=1.0, metadata=param(
        unit="s, wall", help="lockstep: fail-safe when the command has not arrived within this", check=positive))
    engine: str = field(default="native", metadata=param(
        help="plant integrator: native (the planner's Pinocchio model) or mujoco (the URDF and the scene in MuJoCo, "
             "with contact)", check=one_of(*ENGINES)))
    contact_friction: float = field(default=-1.0, metadata=param(
        help="engine mujoco: Coulomb friction of the robot's contacts (the tip on the surface); -1: the robot YAML's "
             "contact.friction", check=Check(lambda v: v == -1.0 or v >= 0.0, ">= 0, or -1 for the robot YAML's")))


SIMULATOR = (declared(SimulatorNodeSettings, "engine", "contact_friction", "rate", "publish_rate", "clock_rate",
                      "command_timeout", "failsafe", "status_period", "rtf_log_period", "lockstep", "lockstep_timeout")
             + declared(SimulationConfig, "integrator", "disturbance") + declared(ModelError)
             + declared(DisturbanceConfig))
SIMULATOR_RUN_TIME = declared(SimulatorNodeSettings, "real_time_factor")      # changeable while the node runs
SIMULATOR_PARAMETERS = declared(ScenarioParameters) + SIMULATOR + SIMULATOR_RUN_TIME


# ---------------------------------------------------------------------------- controller_node
@dataclass(frozen=True)
class ControllerNodeSettings:
    """The controller node's parameters (besides the scenario ones); all read-only. Its rate is the robot's
    `controller.rate` (the planner's too), not a parameter."""

    max_start_deviation: float = field(default=0.05, metadata=param(
        unit="m", help="reject a reference whose first tip position is farther", check=non_negative))
    max_start_angle: float = field(default=0.3, metadata=param(
        unit="rad", help="reject a pointing reference whose first axis is farther", check=non_negative))
    continuity_tolerance: float = field(default=0.002, metadata=param(
        unit="m", help="keep the controller state when a reference starts this close to the hold",
        check=non_negative))
    max_start_delay: float = field(default=30.0, metadata=param(
        unit="s", help="reject a reference stamped more than this in the future", check=non_negative))
    state_timeout: float = field(default=0.1, metadata=param(
        unit="s, node clock", help="stop commanding when the latest state is older than this", check=positive))
    max_state_jump: float = field(default=0.05, metadata=param(
        unit="m", help="re-hold when the vehicle is this far from the controller's reference", check=non_negative))
    status_rate: float = field(default=10.0, metadata=param(
        unit="Hz, node clock", help="controller_status rate", check=positive))
    feedback_period: float = field(default=0.1, metadata=param(
        unit="s of wall clock", help="execute_task_trajectory feedback period (feedback at >= 5 Hz)",
        check=within(0.005, 0.2)))
    rest_speed: float = field(default=0.01, metadata=param(
        unit="m/s, rad/s", help="canceled: at rest when the vehicle and the arm joints are slower than this",
        check=positive))
    rest_tolerance: float = field(default=0.005, metadata=param(
        unit="m", help="canceled: at rest when the tip is also this close to the held point", check=positive))
    rest_timeout: float = field(default=10.0, metadata=param(
        unit="s, node clock", help="canceled: the result is sent at rest or after this", check=positive))
    contact_preload: float = field(default=0.0, metadata=param(
        unit="m", help="command the tip this deep into the inspection surface along its normal (a contact preload; "
                       "0: the plan's reference, the paper's)", check=within(0.0, 0.005)))


CONTROLLER = declared(ControllerNodeSettings)
CONTROLLER_PARAMETERS = declared(ScenarioParameters) + CONTROLLER


# ---------------------------------------------------------------------------- planner_node
@dataclass(frozen=True)
class PlannerNodeSettings:
    """The planner node's own parameters; its search parameters are PlannerConfig's and ShortcutConfig's."""

    path_period: float = field(default=0.02, metadata=param(
        unit="s", help="between the poses of the response Path", check=at_least(0.001)))
    trajectory_period: float = field(default=0.01, metadata=param(
        unit="s", help="between the points of planned_trajectory", check=at_least(0.001)))
    execution_delay: float = field(default=0.5, metadata=param(
        unit="s", help="time origin of a plan = node clock at publication + this; 0: stamp 0 (a controller then "
                       "starts it on receipt)", check=within(0.0, 30.0)))
    state_timeout: float = field(default=0.5, metadata=param(
        unit="s of the node clock", help="a current state older than this is waited for (within the request's "
                                         "budget)", check=positive))
    max_start_speed: float = field(default=0.05, metadata=param(
        unit="m/s, rad/s", help="refuse to plan from a current state moving faster than this (largest |v| "
                                "component)", check=positive))
    replan: bool = field(default=False, metadata=param(
        help="plan_and_execute: a plan a scene change invalidates during its execution is planned again from the "
             "stopped robot in the new scene"))
    replan_attempts: int = field(default=3, metadata=param(
        help="plan_and_execute with replan: at most this many new plans per goal", check=within(0, 100)))
    replan_horizon: float = field(default=1.0, metadata=param(
        unit="s of the node clock", help="plan_and_execute with replan: the new plan starts this long after the "
                                         "cancel, from the state predicted there (the braking, then the hold), "
                                         "planned while the robot brakes; 0, or a plan not ready in time: planned "
                                         "from the robot once it rests", check=within(0.0, 10.0)))
    execution_lost_timeout: float = field(default=5.0, metadata=param(
        unit="s of wall clock", help="plan_and_execute: the controller is lost after this long without feedback",
        check=positive))
    search_niceness: int = field(default=10, metadata=param(
        help="the search process runs this much nicer than the node (0: as the node); the simulator and "
             "controller keep their CPU share", check=within(0, 19)))


@dataclass(frozen=True)
class PointCloudSettings:
    """The planner node's point-cloud input (ros/point_cloud_input.py, core/scene/point_cloud.py); read at start-up."""

    point_cloud_topic: str = field(default="", metadata=param(
        help="sensor_msgs/PointCloud2 topic whose occupancy becomes the scene object `point_cloud` (an OcTree); "
             "empty: no point cloud input"))
    point_cloud_reliability: str = field(default="reliable", metadata=param(
        help="QoS reliability of the cloud subscription (depth 1): reliable (a cloud of millions of points, "
             "fragmented, crosses processes; it does not match a best-effort publisher, which is logged) or "
             "best_effort (matches any publisher; Fast DDS dropped clouds of 1 million points and more)",
        check=one_of("reliable", "best_effort")))
    point_cloud_resolution: float = field(default=0.02, metadata=param(
        unit="m", help="voxel side of the cloud's OcTree", check=within(0.005, 1.0)))
    point_cloud_max_range: float = field(default=5.0, metadata=param(
        unit="m", help="points farther than this from the sensor's origin are dropped (0: no limit)",
        check=non_negative))
    point_cloud_padding: float = field(default=0.03, metadata=param(
        unit="m", help="self filter: points within the robot's shapes grown by this are dropped", check=non_negative))
    point_cloud_max_points: int = field(default=300000, metadata=param(
        help="a larger cloud is decimated to this many points; one over 10 x this is refused", check=positive))
    point_cloud_period: float = field(default=0.5, metadata=param(
        unit="s of wall clock", help="at most one cloud per period is taken into the scene (the others are "
                                     "dropped, the latest kept for the next slot)", check=non_negative))
    point_cloud_state_tolerance: float = field(default=0.05, metadata=param(
        unit="s", help="a cloud in the body frame is placed with the recorded state nearest its stamp, at most "
                       "this far from it (else refused)", check=positive))


# All of them can be changed at run time (`ros2 param set /planner ...`); a request uses the values in force when
# it arrives.
PLANNER = (declared(PlannerConfig, "time_limit", "max_iterations", "seed", "flexible")
           + declared(ShortcutConfig, "attempts", "time_budget",
                      rename={"attempts": "shortcut_attempts", "time_budget": "shortcut_time_limit"})
           + declared(PlannerConfig, "goal_tolerance")
           + declared(PlannerNodeSettings, "path_period", "trajectory_period", "execution_delay", "state_timeout",
                      "max_start_speed", "replan", "replan_attempts", "replan_horizon"))
PLANNER_READ_ONLY = declared(PlannerNodeSettings, "execution_lost_timeout", "search_niceness")
POINT_CLOUD = declared(PointCloudSettings)
PLANNER_PARAMETERS = declared(ScenarioParameters) + PLANNER + PLANNER_READ_ONLY + POINT_CLOUD


# ---------------------------------------------------------------------------- viz_node
@dataclass(frozen=True)
class VizNodeSettings:
    """The Foxglove bridge's parameters (viz_node.py); all read at start-up."""

    host: str = field(default="127.0.0.1", metadata=param(
        help="address the Foxglove WebSocket server binds to (127.0.0.1: this machine only)"))
    port: int = field(default=8765, metadata=param(
        help="port of the Foxglove WebSocket server (0: any free port, logged)", check=within(0, 65535)))
    rate: float = field(default=20.0, metadata=param(
        unit="Hz, wall", help="frame transforms and the executed tip path are sent at this rate (>= 10)",
        check=within(10.0, 200.0)))
    executed_path_points: int = field(default=3000, metadata=param(
        help="the executed tip path keeps this many points at most (one per period; cleared by a new plan)",
        check=at_least(2)))
    record: str = field(default="", metadata=param(
        help="write a rosbag2 MCAP bag of every topic the node reads to this new directory ('': none)"))


VIZ = declared(VizNodeSettings)
VIZ_PARAMETERS = declared(ScenarioParameters) + VIZ
