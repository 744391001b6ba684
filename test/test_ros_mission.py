"""The execute_mission action (ros/mission_server.py): simulator (lockstep), controller and planner as processes, on
two scenes: a two-target mission on the pipe (test/data/pipe_mission.yaml: a slide, then a lift back onto the pipe)
and one on two surfaces of inspection_plant (test/data/plant_mission.yaml: a slide on low_pipe, then a lift onto
the tank) execute through the action, every target reached, the feedback phases in the order of the legs'
segments, each leg's executed tip the predicted one at the predicted instants (<= 0.01 mm); a cancel ends at rest;
bad goals are refused with the reason."""
from __future__ import annotations

import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

# The imports below follow importorskip on purpose (hence noqa: E402).
from aerial_cap_interfaces.action import ExecuteMission  # noqa: E402
from aerial_cap_interfaces.msg import ErrorCode  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from aerial_cap_planner.core.scene.scenario import load_scenario  # noqa: E402
from aerial_cap_planner.ros.conversions import path_arrays  # noqa: E402
from aerial_cap_planner.ros.node_runtime import call_on_executor  # noqa: E402
from ros_helpers import REPO, Processes, Recorder, seconds, status_of, wait_until  # noqa: E402

STARTUP = 180.0
STATUS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# scenario: (mission file, its targets, a valid mission of another scenario)
CASES = {
    "pipe": (REPO / "test" / "data" / "pipe_mission.yaml", ["along", "back"],
             "scenario: inspection_plant\ntargets:\n  - {name: a, surface: floor, point: [0.9, -1.0, 0.0]}\n"),
    "inspection_plant": (REPO / "test" / "data" / "plant_mission.yaml", ["low_pipe_1", "tank_1"],
                         "scenario: pipe\ntargets:\n  - {name: a, point: [-0.5, 0.0, 1.615]}\n"),
}
# the segments of either mission's two legs (core/mission/legs.py): a slide, then a lift
PHASES = ["contact", "settle", "dwell", "retract", "flight", "approach", "settle", "dwell"]
LOCKSTEP_TARGET = 1e-5      # m: executed vs predicted tip at the predicted instants, every leg


@pytest.fixture(scope="module", params=list(CASES))
def system(request, context, tmp_path_factory):
    scenario = request.param
    processes = Processes(tmp_path_factory.mktemp(f"mission_nodes_{scenario}"))
    recorder = None
    try:
        # lockstep as in test_ros_monitor.py: the closed loop is the predicted one whatever the load
        processes.start("simulator_node", {"scenario": scenario, "clearance": 0.0, "lockstep": "true",
                                           "lockstep_timeout": 5.0}, name="simulator")
        for executable in ("controller_node", "planner_node"):
            processes.start(executable, {"scenario": scenario, "clearance": 0.0}, name=executable.split("_")[0])
        recorder = Recorder(context, "mission_recorder")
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
        yield processes, recorder, client, scenario
    finally:
        processes.stop_all()
        if recorder is not None:
            recorder.close()


def send(recorder, client, goal: ExecuteMission.Goal):
    """Send the goal; (accepted goal handle, the feedback messages as they come)."""
    feedback = []
    sent = call_on_executor(recorder.spinner.executor, client.send_goal_async, goal,
                            feedback_callback=lambda m: feedback.append(m.feedback))
    handle = wait_until(lambda: sent.done() and sent.result(), 60.0, what="the goal response")
    assert handle.accepted
    return handle, feedback


def result_of(recorder, handle, timeout: float):
    future = call_on_executor(recorder.spinner.executor, handle.get_result_async)
    return wait_until(lambda: future.done() and future.result(), timeout, what="the result").result


def run_mission(recorder, client, goal: ExecuteMission.Goal, timeout: float = 600.0):
    """Send the goal, wait for its result; (result, feedback messages)."""
    handle, feedback = send(recorder, client, goal)
    return result_of(recorder, handle, timeout), feedback


def at_predicted_instants(poses: list, path: Path, origin: float) -> dict:
    """Executed tip (end_effector_pose) versus a leg's predicted tip (its predicted_path, moved to the controller's
    origin) where both have a sample at the same instant (as ros/client.compare_at_predicted_instants)."""
    t_pred, p_pred, _ = path_arrays(path)
    t_pred = t_pred + (origin - t_pred[0])
    stamps = np.array([seconds(m.header.stamp) for m in poses])
    xyz = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in poses])
    index = np.clip(np.searchsorted(stamps, t_pred), 0, stamps.shape[0] - 1)
    same = np.abs(stamps[index] - t_pred) < 1e-6
    error = np.linalg.norm(xyz[index[same]] - p_pred[same], axis=1)
    return {"samples": int(error.size), "of": int(t_pred.size), "max_m": float(error.max()) if error.size else np.nan,
            "start": float(t_pred[0]), "end": float(t_pred[-1])}


@pytest.mark.ros
@pytest.mark.slow
def test_cancel_in_contact_retracts_and_rests(system):
    processes, recorder, client, scenario = system
    mission, targets, _ = CASES[scenario]
    with processes.explain():
        handle, feedback = send(recorder, client, ExecuteMission.Goal(mission_file=str(mission), seed=0))
        # First of the module's tests: the robot at the scenario's start on its inspection surface, the first leg a
        # slide, canceled in contact.
        wait_until(lambda: feedback and feedback[-1].phase == "contact" and feedback[-1].leg_fraction > 0.2,
                   300.0, what="the first leg in contact")
        canceled = time.perf_counter()
        in_contact = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                               for _, m in recorder.get("end_effector_pose", canceled - 0.5)][-1])
        call_on_executor(recorder.spinner.executor, handle.cancel_goal_async)
        result = result_of(recorder, handle, 180.0)
        assert result.error_code.val == ErrorCode.CANCELED, result.message
        assert list(result.targets) == targets[:1] and not result.reached[0] and "CANCELED" in result.reasons[0]
        # the robot braked, then retracted along the surface's normal, and rests there
        assert "retracted from" in result.message and ": SUCCESS" in result.message, result.message
        assert feedback[-1].phase == "retract"
        at_result = recorder.last("end_effector_pose")
        wait_until(lambda: seconds(recorder.last("end_effector_pose").header.stamp) > seconds(at_result.header.stamp)
                   + 1.0, 120.0, what="one more simulated second")
        after = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, m in
                          recorder.get("end_effector_pose", canceled)
                          if seconds(m.header.stamp) >= seconds(at_result.header.stamp)])
        drift = float(np.linalg.norm(after - after[0], axis=1).max())
        away = float(np.linalg.norm(after[-1] - in_contact))
        print(f"\n{scenario}: canceled in the first leg's contact: {result.message}; the tip {away:.3f} m from where "
              f"it was in contact, moved {drift * 1e3:.3f} mm in the simulated second after the result")
        assert 0.08 < away < 0.35
        assert drift < 5e-3         # the controller's rest_tolerance (config/params/controller_node.yaml)
        # the module's next missions start in contact: the robot back at the scenario's start, the controller holding
        reset = time.perf_counter()
        assert recorder.call(Trigger, "/simulator/reset", Trigger.Request()).success
        loaded = load_scenario(scenario)
        start = loaded.tip_surface.point(loaded.tip_surface.coordinates(loaded.start_tip))   # the tip centre at rest
        wait_until(lambda: np.linalg.norm(tip_of(recorder.last("end_effector_pose")) - start) < 0.01, 60.0,
                   what="the tip back at the start")
        wait_until(lambda: any(status_of(m)["message"] == "idle" for _, m in recorder.get("controller_status", reset)),
                   60.0, what="the controller holding after the reset")
        held = seconds(recorder.last("end_effector_pose").header.stamp)
        wait_until(lambda: seconds(recorder.last("end_effector_pose").header.stamp) > held + 1.0, 60.0,
                   what="a simulated second of the hold")


def tip_of(pose: PoseStamped) -> np.ndarray:
    return np.array([pose.pose.position.x, pose.pose.position.y, pose.pose.position.z])


@pytest.mark.ros
@pytest.mark.slow
def test_a_mission_executes_through_the_action(system):
    processes, recorder, client, scenario = system
    mission, targets, _ = CASES[scenario]
    with processes.explain():
        asked = time.perf_counter()
        result, feedback = run_mission(recorder, client, ExecuteMission.Goal(mission_file=str(mission), seed=0))
        assert result.error_code.val == ErrorCode.SUCCESS, result.message
        assert list(result.targets) == targets and all(result.reached), result.reasons
        # the phases in the order of the segments (each feedback's phase is at or after the one before)
        phases = [(f.target_index, f.phase) for f in feedback]
        assert phases[0] == (0, "planning")
        executing = [(k, p) for k, p in phases if p != "planning"]
        position = [3 * k + PHASES[3 * k:].index(p) for k, p in executing]
        assert position == sorted(position), executing
        assert {p for _, p in executing} == set(PHASES)
        assert [f.progress for f in feedback] == sorted(f.progress for f in feedback)
        # every leg executed as predicted, at the predicted instants
        paths = [m for _, m in recorder.get("predicted_path", asked)]
        assert len(paths) == 2
        poses = [m for _, m in recorder.get("end_effector_pose", asked)]
        origins = [seconds(o) for o in result.origins]
        figures = [at_predicted_instants(poses, path, origin) for path, origin in zip(paths, origins)]
        print(f"\n{scenario}:")
        for k, (name, f) in enumerate(zip(result.targets, figures)):
            gap = f["start"] - figures[k - 1]["end"] if k else float("nan")
            print(f"leg {k + 1} ({name}): executed vs predicted max {f['max_m'] * 1e3:.2e} mm at {f['samples']} of "
                  f"{f['of']} predicted instants; planned in {result.planning_time[k]:.2f} s, waited "
                  f"{result.wait_for_planning[k]:.2f} s for it; {gap:.3f} s (node clock) after the previous leg; "
                  f"time in contact {result.time_in_contact[k]:.2f} s, dwell error (predicted) "
                  f"{result.dwell_max_tip_error[k] * 1e3:.4f} mm, max tracking error "
                  f"{result.max_tracking_error[k] * 1e3:.3f} mm")
        for f in figures:
            # best effort: poses are lost on a loaded machine (30-80 % of the instants matched at load 4-6)
            assert f["samples"] >= 0.2 * f["of"] and f["max_m"] <= LOCKSTEP_TARGET
        assert result.wait_for_planning[1] == 0.0          # the second leg was ready when the first one ended


# After the mission above the tip rests on that mission's last surface: inspection_plant's tank (not the scenario's
# default surface, which the planner's own start check alone lets the tip touch), pipe's pipe.
NEXT_MISSION = {
    "pipe": "scenario: pipe\ntargets:\n  - {name: again, point: [-0.6, 0.0, 1.615], dwell: 0.5}\n",
    "inspection_plant": "scenario: inspection_plant\ntargets:\n  - {name: tank_2, surface: tank, coordinates: [0.2, "
                        "0.0], dwell: 0.5}\n",
}


@pytest.mark.ros
@pytest.mark.slow
def test_a_mission_starts_on_the_surface_the_tip_touches(system):
    processes, recorder, client, scenario = system
    with processes.explain():
        result, feedback = run_mission(recorder, client, ExecuteMission.Goal(mission_yaml=NEXT_MISSION[scenario],
                                                                             seed=0))
        assert result.error_code.val == ErrorCode.SUCCESS, result.message
        assert all(result.reached), result.reasons
        print(f"\n{scenario}: a mission from where the last one ended: {result.message}")


@pytest.mark.ros
@pytest.mark.parametrize("case", ["missing-file", "unknown-surface", "other-scenario", "no-mission"])
def test_a_bad_goal_is_refused_with_the_reason(system, case):
    processes, recorder, client, scenario = system
    goal, reason = {
        "missing-file": (ExecuteMission.Goal(mission_file="/nonexistent/mission.yaml"), "no such file"),
        "unknown-surface": (ExecuteMission.Goal(mission_yaml=f"scenario: {scenario}\ntargets:\n  - {{name: a, "
                                                             "surface: nope, coordinates: [0.0, 0.0]}\n"),
                            "unknown inspection surface 'nope'"),
        "other-scenario": (ExecuteMission.Goal(mission_yaml=CASES[scenario][2]), f"the node's {scenario!r}"),
        "no-mission": (ExecuteMission.Goal(), "exactly one of mission_file or mission_yaml"),
    }[case]
    with processes.explain():
        result, _ = run_mission(recorder, client, goal, timeout=60.0)
        assert result.error_code.val == ErrorCode.INVALID_REQUEST
        assert result.message.startswith("rejected: ") and reason in result.message, result.message
        assert len(result.targets) == 0
