"""A lift whose free flight is searched by the control-aware RRT (core/mission/flight.py) executed through the
execute_mission action: simulator (lockstep), controller and planner as processes on tank_room, a slide on the pipe
then a lift onto the tank in the next room (no straight flight: the partition; no fixed detour: the roof and the
doorway off to the north). Both legs reached, each leg's executed tip the predicted one at the predicted instants."""
from __future__ import annotations

import time

import pytest

rclpy = pytest.importorskip("rclpy")

# The imports below follow importorskip on purpose (hence noqa: E402).
from aerial_cap_interfaces.action import ExecuteMission  # noqa: E402
from aerial_cap_interfaces.msg import ErrorCode  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

from ros_helpers import Processes, Recorder, seconds, status_of, wait_until  # noqa: E402
from test_ros_mission import LOCKSTEP_TARGET, STARTUP, STATUS, at_predicted_instants, run_mission  # noqa: E402

# from the scenario's start on the pipe's top: a slide along the pipe, then the lift through the doorway
MISSION = """scenario: tank_room
targets:
  - {name: pipe_1, surface: pipe, coordinates: [-0.4, -0.5], dwell: 0.5}
  - {name: tank_1, surface: tank, coordinates: [0.4, 0.5], dwell: 0.5}
"""


@pytest.mark.ros
@pytest.mark.slow
def test_a_searched_flight_executes_through_the_action(context, tmp_path):
    processes = Processes(tmp_path)
    recorder = None
    try:
        processes.start("simulator_node", {"scenario": "tank_room", "clearance": 0.0, "lockstep": "true",
                                           "lockstep_timeout": 5.0}, name="simulator")
        processes.start("controller_node", {"scenario": "tank_room", "clearance": 0.0}, name="controller")
        # the scenario's margin; the iterations, not the wall clock, bound the searches (a loaded machine)
        processes.start("planner_node", {"scenario": "tank_room", "time_limit": 600.0}, name="planner")
        recorder = Recorder(context, "mission_flight_recorder")
        recorder.record(PoseStamped, "end_effector_pose", QoSProfile(depth=1000,
                        reliability=ReliabilityPolicy.BEST_EFFORT), keep=200000)
        recorder.record(DiagnosticStatus, "controller_status", STATUS)
        recorder.record(DiagnosticStatus, "planner_status", STATUS)
        recorder.record(Path, "predicted_path", STATUS)
        with processes.explain():
            wait_until(lambda: any(status_of(m).get("current_state") == "received" for _, m in
                                   recorder.get("planner_status")), STARTUP, what="the planner with the current state")
            wait_until(lambda: recorder.get("controller_status")
                       and status_of(recorder.last("controller_status"))["message"] == "idle", STARTUP,
                       what="the controller holding")
            client = ActionClient(recorder.node, ExecuteMission, "execute_mission")
            assert client.wait_for_server(timeout_sec=60.0)
            asked = time.perf_counter()
            result, feedback = run_mission(recorder, client, ExecuteMission.Goal(mission_yaml=MISSION, seed=0))
            assert result.error_code.val == ErrorCode.SUCCESS, result.message
            assert list(result.targets) == ["pipe_1", "tank_1"] and all(result.reached), result.reasons
            assert "flight" in {f.phase for f in feedback if f.target_index == 1}
            paths = [m for _, m in recorder.get("predicted_path", asked)]
            poses = [m for _, m in recorder.get("end_effector_pose", asked)]
            figures = [at_predicted_instants(poses, path, seconds(origin))
                       for path, origin in zip(paths, result.origins)]
            assert len(figures) == 2
            for name, f, planned, waited in zip(result.targets, figures, result.planning_time,
                                                result.wait_for_planning):
                print(f"\ntank_room leg {name}: executed vs predicted max {f['max_m'] * 1e3:.2e} mm at "
                      f"{f['samples']} of {f['of']} predicted instants; planned in {planned:.2f} s, waited "
                      f"{waited:.2f} s for it")
                # best effort: poses are lost on a loaded machine (as test_ros_mission)
                assert f["samples"] >= 0.2 * f["of"] and f["max_m"] <= LOCKSTEP_TARGET
    finally:
        processes.stop_all()
        if recorder is not None:
            recorder.close()
