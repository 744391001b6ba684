r"""The nodes of aerial_cap_planner with their shipped parameter files: the three of `aerial-cap demo`, and viz_node.

    ros2 launch aerial_cap_planner demo.launch.py [scenario:=low_passage] [scenario_file:=/path/scene.yaml]
                                                  [lockstep:=false] [viz:=true]

Every node reads share/aerial_cap_planner/config/params/<executable>.yaml (found through the ament index), then
the launch arguments: `scenario` and `scenario_file` go to every node, which must plan, control, simulate (and draw)
the same scene; `lockstep` to the simulator (true, as in `aerial-cap demo`: each control period is integrated
with the controller's command for that period's state, so the executed closed loop is the planned one; false:
the wall-clock schedule of the parameter file); `viz` (false) adds viz_node, the run live in Foxglove on
ws://127.0.0.1:8765 (its parameter file). The controller and the planner run on the simulator's /clock
(`use_sim_time: true` in their parameter files), the simulator on its own. Then plan from the current state:

    ros2 service call /plan nav_msgs/srv/GetPlan \
      "{goal: {header: {frame_id: world}, pose: {position: {x: 1.0, y: -0.11, z: 1.57}}}, tolerance: 0.0}"

docs/ros_interfaces.md lists every topic, service, action and parameter.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = "aerial_cap_planner"
# executable (installed to lib/aerial_cap_planner by setup.cfg) -> node name (the nodes' NODE_NAME)
NODES = {"simulator_node": "simulator", "controller_node": "controller", "planner_node": "planner",
         "viz_node": "viz"}
# executable -> the boolean launch argument that starts it (the others always start)
OPTIONAL = {"viz_node": "viz"}


def generate_launch_description() -> LaunchDescription:
    params = os.path.join(get_package_share_directory(PACKAGE), "config", "params")
    arguments = [
        DeclareLaunchArgument("scenario", default_value="pipe",
                              description="shipped scenario of all three nodes (config/scenarios/NAME.yaml)"),
        DeclareLaunchArgument("scenario_file", default_value="",
                              description="a scenario YAML file for all three nodes; overrides scenario if given"),
        DeclareLaunchArgument("lockstep", default_value="true", choices=["true", "false"],
                              description="simulator in lockstep with the controller (false: on the wall clock)"),
        DeclareLaunchArgument("viz", default_value="false", choices=["true", "false"],
                              description="also start viz_node: the run live in Foxglove (params/viz_node.yaml)"),
    ]
    # Strings stay strings (a scenario named like a YAML number or boolean too).
    scene = {"scenario": ParameterValue(LaunchConfiguration("scenario"), value_type=str),
             "scenario_file": ParameterValue(LaunchConfiguration("scenario_file"), value_type=str)}
    own = {"simulator_node": {"lockstep": ParameterValue(LaunchConfiguration("lockstep"), value_type=bool)}}
    nodes = [Node(package=PACKAGE, executable=executable, name=name, output="screen",
                  parameters=[os.path.join(params, f"{executable}.yaml"), {**scene, **own.get(executable, {})}],
                  condition=IfCondition(LaunchConfiguration(OPTIONAL[executable])) if executable in OPTIONAL else None)
             for executable, name in NODES.items()]
    return LaunchDescription(arguments + nodes)
