"""planner_node: the plan service (nav_msgs/GetPlan), its topics and its bad-input battery; in-process (nodes
constructed directly, rclpy executors) and as the real executables (simulator, controller, planner processes,
always stopped at the end), including a short plan executed end to end both ways (client republish and the
`planned_trajectory:=reference_trajectory` remap). The message builders of the planner are tested first,
without DDS.

Nearby goals (0.3 m along the pipe from the start) keep the searches short; the busy case plans to the
scenario's far goal. Generous timeouts, no tight timing asserts.
"""
from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

# The imports below follow importorskip on purpose (hence noqa: E402): without rclpy this module is skipped,
# not an import error.
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from nav_msgs.srv import GetPlan  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop  # noqa: E402
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig  # noqa: E402
from aerial_cap_planner.core.scene.scenario import load_scenario  # noqa: E402
from aerial_cap_planner.core.planning.search_space import SearchSpace  # noqa: E402
from aerial_cap_planner.core.plan.result import PlannedTrajectory  # noqa: E402
from aerial_cap_planner.core.planning.task_space import hover_then_move  # noqa: E402
from aerial_cap_planner.ros import conversions as C  # noqa: E402
from ros_helpers import (Recorder, plain_reference_msg, seconds, status_of, stop_in_process, tip_position,  # noqa: E402
                         wait_until)

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# planner_status is latched: a recorder that joins late still gets the last one (e.g. `current state received`)
STATUS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
STARTUP = 90.0
START_TIP = np.array([-1.0, 0.0, 1.615])          # pipe: the tip centre at the scenario's start
NEAR_GOAL = [-0.7, 0.0, 1.615]                     # 0.3 m along the axis
FAR_GOAL = [1.0, -0.11, 1.57]                      # the scenario's goal, past the valve
VALVE = [0.0, 0.0, 1.615]                          # under the valve actuator: inside it


@pytest.fixture(scope="module")
def near_plan(loop):
    planner = ControlAwarePlanner(loop, PlannerConfig(time_limit=30.0))
    plan = planner.solve(loop.start_state(), np.array(NEAR_GOAL))
    assert plan.success, plan.failure_reason
    return planner, plan


# ====================================================================================================== no DDS
class TestMessages:
    """The planner's message builders, without DDS."""

    def test_reference_to_msg_is_the_plain_message(self, loop):
        x0 = loop.search_point(loop.scenario.start_tip)
        reference = hover_then_move(loop.task_space, x0, x0 + np.array([0.3, 0.4]), 0.1, 1.0, dt=0.001, settle=0.1)
        task = loop.task_space.controller_task()
        fast = C.reference_to_msg(reference, task, stamp=3.25, stride=10)
        assert fast == plain_reference_msg(reference, task, stamp=3.25, stride=10)
        flexible = ClosedLoop.build(load_scenario("low_passage"))
        space = flexible.task_space.with_extra("base_height")
        x0 = np.append(flexible.search_point(flexible.scenario.start_tip), 1.2)
        reference = hover_then_move(space, x0, x0 + np.array([0.2, 0.0, -0.1]), 0.1, 1.0, dt=0.01)
        fast = C.reference_to_msg(reference, space.controller_task(), stamp=1.0, stride=3, position=[0.5, 0.2, 0.0])
        assert fast.joint_names == ["end_effector", "base_link"]
        assert fast == plain_reference_msg(reference, space.controller_task(), stamp=1.0, stride=3,
                                           position=[0.5, 0.2, 0.0])

    def test_plan_messages(self, loop, near_plan):
        planner, plan = near_plan
        t0 = float(plan.trajectory.t[0])
        path = C.planned_path(plan.trajectory, True, 10.0 - t0, 0.02)
        t, xyz, quat = C.path_arrays(path)
        assert path.header.frame_id == "world" and seconds(path.header.stamp) == pytest.approx(10.0)
        assert t[0] == pytest.approx(10.0) and np.all(np.diff(t) > 0) and np.diff(t).max() <= 0.02 + 1e-9
        assert t[-1] == pytest.approx(10.0 + plan.trajectory.duration)
        np.testing.assert_allclose(xyz[-1], plan.trajectory.tip[-1], atol=1e-12)
        # orientation: x axis along the desired direction of the last link
        np.testing.assert_allclose(C.axis_x(quat[-1:])[0], plan.trajectory.y[-1, 3:6], atol=1e-9)
        reference, task = C.planned_reference(plan.trajectory, plan.motion, planner.space, loop.plant_model)
        assert task == loop.task_space.controller_task()
        msg = C.reference_to_msg(reference, task, stamp=10.0, stride=10)
        parsed = C.reference_from_msg(msg, task)
        assert parsed.stamp == pytest.approx(10.0)
        assert parsed.reference.t[-1] == pytest.approx(plan.trajectory.duration)
        np.testing.assert_allclose(parsed.reference.y[0], plan.trajectory.y[0, :6], atol=1e-12)
        tip_path, base_path = C.predicted_paths(plan.motion, loop.plant_model, 10.0 - t0)
        tt, txyz, _ = C.path_arrays(tip_path)
        np.testing.assert_allclose(tt, plan.motion.t + 10.0 - t0, atol=1e-9)
        np.testing.assert_allclose(txyz, plan.motion.tip, atol=1e-12)
        np.testing.assert_allclose(C.path_arrays(base_path)[1], plan.motion.q[:, :3], atol=1e-12)

    def test_tree_markers_round_trip(self, near_plan):
        _, plan = near_plan
        markers = C.tree_markers(plan.tree_vertices, plan.tree_parents, plan.tree_edges, plan.trajectory.tip[::10],
                                 plan.goal, 2.0)
        kinds = {m.ns: m.type for m in markers.markers}
        assert markers.markers[0].action == Marker.DELETEALL
        assert kinds["tree_edges"] == Marker.LINE_LIST and kinds["tree_vertices"] == Marker.POINTS
        assert kinds["solution"] == Marker.LINE_STRIP and kinds["goal"] == Marker.SPHERE
        edges = next(m for m in markers.markers if m.ns == "tree_edges")
        assert len(edges.points) % 2 == 0 and len(edges.points) > 0
        tree = C.tree_from_markers(markers)
        np.testing.assert_allclose(tree["vertices"], plan.tree_vertices)
        np.testing.assert_allclose(tree["goal"], plan.goal)
        assert len(tree["edges"]) == sum(1 for i, e in enumerate(plan.tree_edges)
                                         if plan.tree_parents[i] >= 0 and len(e))

    def test_flexible_components_filled_from_the_prediction(self):
        """A plan that used base_height only part of the time: elsewhere the height comes from the predicted
        controller reference q^d (linearly interpolated), its rate from v^d."""
        loop = ClosedLoop.build(load_scenario("low_passage"))
        space = SearchSpace.of(loop.scenario)
        start = loop.start_state()
        n = 101
        t = np.linspace(0.0, 1.0, n)
        level = np.where(t > 0.5, 1, 0)
        width = 6 + len(space.names) if loop.scenario.pointing else 3 + len(space.names)
        y = np.full((n, width), np.nan)
        base = 6 if loop.scenario.pointing else 3
        y[:, :base] = loop.task_space.hold(t, loop.search_point(loop.scenario.start_tip)).y
        y[level == 1, base] = 1.3
        trajectory = PlannedTrajectory(t, level, tuple(space.base.controller_task().names) + space.names,
                                       y, np.where(np.isnan(y), np.nan, 0.0), np.where(np.isnan(y), np.nan, 0.0))
        motion_t = np.linspace(0.0, 1.0, 11)
        q = np.tile(start.q, (11, 1))
        q[:, 2] = 1.1 + 0.2 * motion_t                       # vehicle height rising 0.2 m/s
        nv = start.v.shape[0]
        v = np.zeros((11, nv))
        controller = np.hstack([q, v, np.zeros((11, nv))])
        motion = SimpleNamespace(t=motion_t, q=q, controller=controller)
        reference, task = C.planned_reference(trajectory, motion, space, loop.plant_model)
        assert "base_height" in task.names
        col = task.slice("base_height").start
        early = t <= 0.5
        np.testing.assert_allclose(reference.y[early, col], 1.1 + 0.2 * t[early], atol=1e-12)
        np.testing.assert_allclose(reference.y[~early, col], 1.3)
        assert np.all(np.isfinite(reference.y)) and np.all(np.isfinite(reference.ydd))


# ====================================================================================================== helpers
def plan_request(goal, start=None, frame="world", start_frame="world", tolerance=0.0) -> GetPlan.Request:
    request = GetPlan.Request()
    request.goal.header.frame_id = frame
    request.goal.pose.position.x, request.goal.pose.position.y, request.goal.pose.position.z = (float(v) for v in goal)
    request.goal.pose.orientation.w = 1.0
    if start is not None:
        request.start.header.frame_id = start_frame
        request.start.pose.position.x, request.start.pose.position.y, request.start.pose.position.z = (
            float(v) for v in start)
        request.start.pose.orientation.w = 1.0
    request.tolerance = tolerance
    return request


def planner_status_after(recorder: Recorder, since: float, timeout: float = 30.0, topic: str = "planner_status",
                         outcome: str | None = None) -> dict:
    def found():
        for _, msg in recorder.get(topic, since):
            s = status_of(msg)
            s["level"] = msg.level
            if s.get("outcome") != "ready" and (outcome is None or s.get("outcome") == outcome):
                return s
        return None
    return wait_until(found, timeout, what=f"a {topic} after the request")


def wait_planner_state(recorder: Recorder, topic: str = "planner_status", timeout: float = STARTUP) -> None:
    """Until the planner reports that it has the current state (every status says so since it arrived)."""
    wait_until(lambda: any(status_of(m).get("current_state") == "received" for _, m in recorder.get(topic)),
               timeout, what=f"{topic}: the planner has the current state")


def call(recorder: Recorder, request, timeout: float = 60.0, service: str = "plan",
         status_topic: str = "planner_status"):
    """(response, status, seconds) of one plan request."""
    sent = time.perf_counter()
    response = recorder.call(GetPlan, service, request, timeout=timeout)
    elapsed = time.perf_counter() - sent
    return response, planner_status_after(recorder, sent, topic=status_topic), elapsed


def latched(recorder: Recorder, msg_type, topic: str, stamp: float, timeout: float = 30.0):
    """The message of a transient-local topic whose header stamp is `stamp` (a MarkerArray: its markers')."""
    if not recorder.get(topic):
        recorder.record(msg_type, topic, LATCHED)

    def found():
        for _, msg in reversed(recorder.get(topic)):
            header = msg.header if hasattr(msg, "header") else next(
                (m.header for m in msg.markers if m.action != Marker.DELETEALL), None)
            if header is not None and abs(seconds(header.stamp) - stamp) < 1e-6:
                return msg
        return None
    return wait_until(found, timeout, what=f"{topic} stamped {stamp:.3f}")


STATISTICS = ("planning_time_s", "accepted_nodes", "rejected_nodes", "trajectory_time_s", "path_length_m",
              "time_share_steering", "time_share_collision", "time_share_neighbor", "time_share_path",
              "time_share_guide", "core_time_s")


def bad_cases():
    nan, inf = float("nan"), float("inf")

    def with_orientation(request):
        request.goal.pose.orientation.x = nan
        return request
    return [
        ("NaN goal", plan_request([nan, 0.0, 1.615]), "NaN or inf"),
        ("inf goal", plan_request([-0.7, 0.0, inf]), "NaN or inf"),
        ("NaN orientation", with_orientation(plan_request(NEAR_GOAL)), "orientation.x"),
        ("goal in collision", plan_request(VALVE), "inside obstacle 'valve'"),
        ("goal off the surface", plan_request([0.5, 0.0, 1.68]), "off the inspection surface"),
        ("goal outside the workspace", plan_request([2.5, 0.0, 1.615]), "outside the workspace"),
        ("goal in another frame", plan_request(NEAR_GOAL, frame="map"), "goal.header.frame_id is 'map'"),
        ("goal without a frame", plan_request(NEAR_GOAL, frame=""), "goal.header.frame_id is ''"),
        ("start in another frame", plan_request(NEAR_GOAL, start=START_TIP, start_frame="base_link"),
         "start.header.frame_id is 'base_link'"),
        ("start in collision", plan_request(NEAR_GOAL, start=VALVE), "the start is inside obstacle 'valve'"),
        ("NaN start", plan_request(NEAR_GOAL, start=[-0.9, nan, 1.615]), "NaN or inf"),
        ("negative tolerance", plan_request(NEAR_GOAL, tolerance=-0.1), "tolerance must be >= 0"),
        ("NaN tolerance", plan_request(NEAR_GOAL, tolerance=nan), "tolerance must be >= 0"),
    ]


def check_success(response, status, goal, start_tip):
    poses = response.plan.poses
    assert poses, status
    assert status["outcome"] == "success" and status["level"] == DiagnosticStatus.OK
    assert status["message"].startswith("success")
    for key in STATISTICS:
        assert math.isfinite(float(status[key])), key
    assert int(status["accepted_nodes"]) >= 1
    t, xyz, _ = C.path_arrays(response.plan)
    assert response.plan.header.frame_id == "world" and all(p.header.frame_id == "world" for p in poses)
    assert seconds(response.plan.header.stamp) == pytest.approx(float(status["origin"]), abs=1e-3)
    assert t[0] == pytest.approx(seconds(response.plan.header.stamp), abs=1e-6)
    assert np.all(np.diff(t) > 0)
    assert np.linalg.norm(xyz[0] - start_tip) < 0.01
    assert np.linalg.norm(xyz[-1] - np.asarray(goal)) <= float(status["goal_tolerance"]) + 0.02
    return t, xyz


# ====================================================================================================== in-process
class Spinner:
    """Spins one node with a single-threaded executor in a thread (the planner's service has its own)."""

    def __init__(self, context, node):
        import threading

        from rclpy.executors import SingleThreadedExecutor
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(node)
        self.context = context
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop.is_set() and rclpy.ok(context=self.context):
            self.executor.spin_once(timeout_sec=0.05)

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=10)
        self.executor.shutdown(timeout_sec=1)


@pytest.fixture(scope="class")
def inprocess(context):
    from aerial_cap_planner.ros.planner_node import PlannerNode
    from aerial_cap_planner.ros.simulator_node import SimulatorNode
    # Without the safety margin (see `system` below): the busy test's goal past the valve then plans in seconds.
    simulator = SimulatorNode(context=context, parameter_overrides=[Parameter("clearance", value=0.0)])
    planner = PlannerNode(context=context, parameter_overrides=[Parameter("use_sim_time", value=True),
                                                                # plans end on success, not on the clock: the
                                                                # search runs niced and a loaded machine starves it
                                                                Parameter("time_limit", value=120.0),
                                                                Parameter("clearance", value=0.0)])
    spinners = [Spinner(context, simulator), Spinner(context, planner)]
    recorder = Recorder(context, "planner_recorder")
    recorder.record(PoseStamped, "end_effector_pose")
    recorder.record(DiagnosticStatus, "planner_status", STATUS)
    try:
        wait_until(lambda: recorder.get("end_effector_pose"), STARTUP, what="the simulator")
        wait_planner_state(recorder)
        yield simulator, planner, recorder
    finally:
        stop_in_process(recorder, spinners, (planner, simulator))


@pytest.mark.ros
class TestInProcess:
    """Planner, simulator and controller nodes constructed in this process."""

    def test_round_trip_from_the_current_state(self, inprocess, loop):
        _, _, recorder = inprocess
        tip = tip_position(recorder.get("end_effector_pose")[-1][1])
        response, status, _ = call(recorder, plan_request(NEAR_GOAL))
        check_success(response, status, NEAR_GOAL, tip)
        assert status["start"] == "current_state"
        origin = seconds(response.plan.header.stamp)
        trajectory = latched(recorder, MultiDOFJointTrajectory, "planned_trajectory", origin)
        assert trajectory.header.frame_id == "world" and list(trajectory.joint_names) == ["end_effector"]
        parsed = C.reference_from_msg(trajectory, loop.task_space.controller_task())
        first = response.plan.poses[0].pose.position
        np.testing.assert_allclose(parsed.reference.y[0, :3], [first.x, first.y, first.z], atol=1e-9)
        last_pose = seconds(response.plan.poses[-1].header.stamp)
        assert parsed.reference.t[-1] == pytest.approx(last_pose - origin, abs=1e-6)
        assert len(trajectory.points) == int(status["trajectory_points"])
        predicted = latched(recorder, Path, "predicted_path", origin)
        assert len(predicted.poses) > 10
        assert latched(recorder, Path, "predicted_base_path", origin).poses
        tree = latched(recorder, MarkerArray, "planning_tree", origin)
        types = {m.ns: m.type for m in tree.markers}
        assert types["tree_edges"] == Marker.LINE_LIST and types["tree_vertices"] == Marker.POINTS
        assert types["solution"] == Marker.LINE_STRIP

    def test_from_a_given_start_pose(self, inprocess):
        _, _, recorder = inprocess
        start, goal = [-0.5, 0.0, 1.615], [-0.25, 0.0, 1.615]
        response, status, _ = call(recorder, plan_request(goal, start=start))
        check_success(response, status, goal, np.array(start))
        assert status["start"] == "given_start"

    def test_bad_requests_answered_with_a_reason_and_the_node_keeps_serving(self, inprocess):
        _, planner, recorder = inprocess
        for what, request, reason in bad_cases():
            response, status, elapsed = call(recorder, request)
            assert not response.plan.poses, what
            assert status["outcome"] in ("rejected", "failed"), (what, status)
            assert reason in status["reason"] and reason in status["message"], (what, status["reason"])
            assert status["level"] == DiagnosticStatus.ERROR, what
            assert elapsed < 20.0, what
        response, status, _ = call(recorder, plan_request(NEAR_GOAL))
        assert response.plan.poses and status["outcome"] == "success"

    def test_busy_while_planning_and_subscriptions_go_on(self, inprocess):
        _, planner, recorder = inprocess
        client = recorder.node.create_client(GetPlan, "plan")
        try:
            assert client.wait_for_service(timeout_sec=30)
            sent = time.perf_counter()
            first = client.call_async(plan_request(FAR_GOAL))
            wait_until(lambda: planner._active is not None, 30.0, what="the first plan running")
            stamp = planner._odom.header.stamp
            second = client.call_async(plan_request(NEAR_GOAL))
            wait_until(second.done, 30.0, what="the busy answer")
            busy_at = time.perf_counter()
            assert not second.result().plan.poses
            busy = planner_status_after(recorder, sent, outcome="busy")
            assert "busy" in busy["message"] and busy["level"] == DiagnosticStatus.WARN
            # while the search runs, the planner node's subscriptions are served (the state moves on)
            if planner._active is not None:
                wait_until(lambda: planner._odom.header.stamp != stamp, 10.0, what="odom during the search")
            wait_until(first.done, 150.0, what="the first plan")
            assert first.result().plan.poses
            print(f"\nbusy answered {busy_at - sent:.2f} s after the first request; first plan "
                  f"{time.perf_counter() - sent:.2f} s")
        finally:
            recorder.node.destroy_client(client)


@pytest.mark.ros
class TestInProcessWithoutState:
    """A planner that receives no robot state."""

    def test_no_current_state_within_the_budget(self, context):
        from aerial_cap_planner.ros.planner_node import PlannerNode
        budget = 3.0
        planner = PlannerNode(context=context, cli_args=["--ros-args", "-r", "__node:=planner_blind", "-r",
                                                         "odom:=no_odom", "-r", "plan:=plan_blind"],
                              parameter_overrides=[Parameter("time_limit", value=budget)])
        spinner = Spinner(context, planner)
        recorder = Recorder(context, "blind_recorder")
        recorder.record(DiagnosticStatus, "planner_status", STATUS)
        try:
            response, status, elapsed = call(recorder, plan_request(NEAR_GOAL), service="plan_blind")
            assert not response.plan.poses and "no current state" in status["reason"]
            assert status["current_state"] == "none"
            assert elapsed >= budget - 0.1          # it waited for a state the whole budget
        finally:
            stop_in_process(recorder, [spinner], [planner])


class SyntheticState:
    """Publishes odom + joint_states of one robot state (stamped now on the publishing node's clock) at 50 Hz
    from a thread, as a simulator would; `v` can be changed while it runs."""

    def __init__(self, recorder, loop, prefix: str):
        import threading
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState
        self.recorder, self.loop = recorder, loop
        start = loop.start_state()
        self.q, self.v = start.q.copy(), start.v.copy()
        self.odom = recorder.publisher(Odometry, f"{prefix}_odom")
        self.joints = recorder.publisher(JointState, f"{prefix}_joints")
        self._stop = threading.Event()
        self._thread = None

    def start(self):
        import threading
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        names = self.loop.plant_model.arm_joint_names
        n = len(names)
        while not self._stop.wait(0.02):
            t = self.recorder.node.get_clock().now().nanoseconds * 1e-9
            self.odom.publish(C.odometry_msg(self.q, self.v, t))
            self.joints.publish(C.joint_state_msg(names, self.q[7:], self.v[6:], np.zeros(n), t))

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)


@pytest.fixture
def synthetic(context, loop, request):
    """A planner fed by a SyntheticState (not started) instead of a simulator."""
    from aerial_cap_planner.ros.planner_node import PlannerNode
    name = request.node.name[-20:].replace("[", "_").replace("]", "_")
    prefix = f"synthetic_{abs(hash(name)) % 100000}"
    planner = PlannerNode(context=context, cli_args=["--ros-args", "-r", f"__node:=planner_{prefix}", "-r",
                                                     f"odom:={prefix}_odom", "-r", f"joint_states:={prefix}_joints",
                                                     "-r", f"plan:={prefix}_plan", "-r",
                                                     f"planner_status:={prefix}_status"],
                          parameter_overrides=[Parameter("time_limit", value=120.0)])
    spinner = Spinner(context, planner)
    recorder = Recorder(context, f"{prefix}_recorder")
    recorder.record(DiagnosticStatus, f"{prefix}_status", STATUS)
    state = SyntheticState(recorder, loop, prefix)
    try:
        yield planner, recorder, state, prefix
    finally:
        state.stop()
        stop_in_process(recorder, [spinner], [planner])


@pytest.mark.ros
@pytest.mark.slow
class TestInProcessSyntheticState:
    """A planner fed a state by the test: the start-up race, a moving start."""

    def test_request_before_the_state_is_served_once_it_comes(self, synthetic):
        """The start-up race: the request arrives before any state; the planner waits for it
        within the request's budget instead of refusing."""
        planner, recorder, state, prefix = synthetic
        client = recorder.node.create_client(GetPlan, f"{prefix}_plan")
        try:
            assert client.wait_for_service(timeout_sec=30)
            future = client.call_async(plan_request(NEAR_GOAL))
            wait_until(lambda: planner._active is not None, 30.0, what="the request being served")
            assert not future.done()                 # waiting for the state, not refused
            state.start()
            wait_until(future.done, 150.0, what="the plan")
            assert future.result().plan.poses
            status = planner_status_after(recorder, 0.0, topic=f"{prefix}_status", outcome="success")
            assert status["start"] == "current_state" and status["current_state"] == "received"
        finally:
            recorder.node.destroy_client(client)

    def test_moving_robot_is_refused_with_the_reason(self, synthetic):
        planner, recorder, state, prefix = synthetic
        state.v[0] = 0.3                             # the vehicle moving forward at 0.3 m/s
        state.start()
        wait_planner_state(recorder, f"{prefix}_status")
        response, status, elapsed = call(recorder, plan_request(NEAR_GOAL), service=f"{prefix}_plan",
                                         status_topic=f"{prefix}_status")
        assert not response.plan.poses and status["outcome"] == "rejected"
        assert "the robot is moving (|v[0]| = 0.300 > max_start_speed" in status["reason"]
        assert elapsed < 20.0                        # refused at once, not waited for


# ====================================================================================================== processes
EXEC_NS = "/exec"


@pytest.fixture(scope="class")
def system(context, tmp_path_factory):
    """simulator, controller, planner, and a second planner in namespace /exec whose planned_trajectory is
    remapped onto the controller's reference_trajectory (every plan it makes is executed). Started and stopped
    by the demo's NodeLauncher (the real executables with their parameter files)."""
    from aerial_cap_planner.ros.launcher import NodeLauncher
    # The nodes' mechanics without the safety margin: the busy tests need the scenario's goal past the valve to be
    # a search of seconds, which it is not with the 0.05 m margin (docs/planner.md).
    launcher = NodeLauncher(tmp_path_factory.mktemp("planner_nodes"), {"clearance": 0.0})
    recorder = None
    try:
        # Lockstep (as `make demo`): these tests check plans and their execution, not the wall-clock schedule,
        # which a loaded machine breaks (a 58 ms stall of the simulator made the controller's state 0.165 s old,
        # past its state_timeout, and it gave the execution up). Wall-clock mode is tested in test_ros_nodes.py.
        launcher.start("simulator_node", parameters={"lockstep": True})
        launcher.start("controller_node")
        launcher.start("planner_node")
        launcher.start("planner_node", remaps={"__ns": EXEC_NS, "odom": "/odom", "joint_states": "/joint_states",
                                               "planned_trajectory": "/reference_trajectory"}, name="planner_exec")
        recorder = Recorder(context, "planner_process_recorder")
        recorder.record(PoseStamped, "end_effector_pose")
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        recorder.record(DiagnosticStatus, "planner_status", STATUS)
        recorder.record(DiagnosticStatus, f"{EXEC_NS}/planner_status", STATUS)
        recorder.record(DiagnosticStatus, "controller_status", reliable)
        with explain(launcher):
            wait_until(lambda: recorder.get("end_effector_pose") and recorder.get("controller_status"), STARTUP,
                       what="the simulator and the controller")
            wait_planner_state(recorder)
            wait_planner_state(recorder, f"{EXEC_NS}/planner_status")
        yield launcher, recorder
    finally:
        codes = launcher.stop_all()
        if recorder is not None:
            recorder.close()
        assert all(code == 0 for code in codes.values()), codes      # every node shut down cleanly on SIGINT


class explain:
    """Append the node processes' logs to an assertion failing inside the block."""

    def __init__(self, launcher):
        self.launcher = launcher

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is not None and issubclass(kind, AssertionError):
            raise AssertionError(f"{exc}\n{self.launcher.logs()}") from None
        return False


def controller_status_after(recorder: Recorder, since: float, message: str, timeout: float = 60.0) -> dict:
    """The first controller_status received after `since` (wall) with this message; its receipt time is
    status["_received"] (chain it: `finished` after the `executing` of the same reference)."""
    def found():
        for wall, msg in recorder.get("controller_status", since):
            s = status_of(msg)
            if s["message"] == message:
                s["_received"] = wall
                return s
            assert s["message"] != "rejected" or message == "rejected", s
            # the controller gave the execution up (state stale / jump: a CPU-starved machine)
            assert not (message == "finished" and s["message"] == "idle"), f"execution aborted: {s}"
        return None
    return wait_until(found, timeout, what=f"controller_status {message!r}")


def executed_vs_predicted(recorder: Recorder, predicted: Path, shift: float) -> np.ndarray:
    t_pred, p_pred, _ = C.path_arrays(predicted)
    t_pred = t_pred + shift
    # The poses up to the prediction's end may still be on their way when the controller reports `finished`.
    wait_until(lambda: seconds(recorder.get("end_effector_pose")[-1][1].header.stamp) >= t_pred[-1], 30.0,
               what="end_effector_pose past the predicted path's end")
    rows = [(seconds(m.header.stamp), tip_position(m)) for _, m in recorder.get("end_effector_pose")]
    rows = [(t, p) for t, p in rows if t_pred[0] <= t <= t_pred[-1]]
    assert len(rows) > 100, "too few end_effector_pose samples during the motion"
    t = np.array([r[0] for r in rows])
    p = np.array([r[1] for r in rows])
    q = np.stack([np.interp(t, t_pred, p_pred[:, i]) for i in range(3)], axis=1)
    return np.linalg.norm(p - q, axis=1)


@pytest.mark.ros
class TestProcesses:
    """Planner, simulator and controller as separate executables."""

    def test_graph_names_and_types(self, system):
        launcher, recorder = system
        node = recorder.node
        with explain(launcher):
            def graph():
                topics = dict(node.get_topic_names_and_types())
                services = dict(node.get_service_names_and_types())
                return (topics.get("/planning_tree") and services.get("/plan") and services.get(f"{EXEC_NS}/plan")
                        and (topics, services))
            topics, services = wait_until(graph, 30.0, what="the planner's topics and services")
            assert services["/plan"] == ["nav_msgs/srv/GetPlan"]
            assert topics["/planned_trajectory"] == ["trajectory_msgs/msg/MultiDOFJointTrajectory"]
            assert topics["/planner_status"] == ["diagnostic_msgs/msg/DiagnosticStatus"]
            assert topics["/planning_tree"] == ["visualization_msgs/msg/MarkerArray"]
            assert topics["/predicted_path"] == ["nav_msgs/msg/Path"]
            assert topics["/reference_trajectory"] == ["trajectory_msgs/msg/MultiDOFJointTrajectory"]
            names = {name for name, _ in node.get_node_names_and_namespaces()}
            assert {"simulator", "controller", "planner", "planner_server"} <= names
            publishers = node.get_publishers_info_by_topic("/planned_trajectory")
            assert publishers and publishers[0].qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
            assert publishers[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE

    def test_short_plan_executed_end_to_end_by_republishing(self, system):
        launcher, recorder = system
        with explain(launcher):
            tip = tip_position(recorder.get("end_effector_pose")[-1][1])
            response, status, elapsed = call(recorder, plan_request(NEAR_GOAL))
            check_success(response, status, NEAR_GOAL, tip)
            origin = seconds(response.plan.header.stamp)
            trajectory = latched(recorder, MultiDOFJointTrajectory, "planned_trajectory", origin)
            predicted = latched(recorder, Path, "predicted_path", origin)
            publisher = recorder.publisher(MultiDOFJointTrajectory, "reference_trajectory")
            wait_until(lambda: publisher.get_subscription_count() >= 1, 30.0, what="the controller's subscription")
            start = seconds(recorder.get("end_effector_pose")[-1][1].header.stamp) + 0.5
            trajectory.header.stamp = C.time_msg(start)
            sent = time.perf_counter()
            publisher.publish(trajectory)
            executing = controller_status_after(recorder, sent, "executing", 30.0)
            assert float(executing["reference_origin"]) == pytest.approx(start, abs=0.01)
            # Re-planning from the moving robot: refused with the reason (the search starts at rest).
            wait_until(lambda: np.linalg.norm(tip_position(recorder.get("end_effector_pose")[-1][1]) - tip) > 0.05,
                       30.0, what="the robot moving")
            moving, moving_status, _ = call(recorder, plan_request(FAR_GOAL))
            assert not moving.plan.poses and "the robot is moving" in moving_status["reason"], moving_status
            final = controller_status_after(recorder, executing["_received"], "finished")
            error = executed_vs_predicted(recorder, predicted, start - origin)
            print(f"\nrepublished plan: executed vs predicted tip max {error.max() * 1000:.2f} mm, rms "
                  f"{np.sqrt(np.mean(error ** 2)) * 1000:.2f} mm; response {elapsed:.2f} s "
                  f"(core {float(status['core_time_s']):.2f} s)")
            assert error.max() < 0.01
            assert float(final["max_tracking_error"]) < 0.01

    def test_remapped_planner_executes_its_plan(self, system):
        launcher, recorder = system
        with explain(launcher):
            tip = tip_position(recorder.get("end_effector_pose")[-1][1])
            goal = (tip + np.array([-0.25, 0.0, 0.0])).tolist()        # back along the axis
            sent = time.perf_counter()
            response, status, _ = call(recorder, plan_request(goal), service=f"{EXEC_NS}/plan",
                                       status_topic=f"{EXEC_NS}/planner_status")
            check_success(response, status, goal, tip)
            origin = seconds(response.plan.header.stamp)
            executing = controller_status_after(recorder, sent, "executing", 30.0)
            assert float(executing["reference_origin"]) == pytest.approx(origin, abs=0.01)
            predicted = latched(recorder, Path, f"{EXEC_NS}/predicted_path", origin)
            controller_status_after(recorder, executing["_received"], "finished")
            error = executed_vs_predicted(recorder, predicted, 0.0)
            print(f"\nremapped plan: executed vs predicted tip max {error.max() * 1000:.2f} mm")
            assert error.max() < 0.01

    def test_late_subscriber_sees_the_last_status(self, system):
        """planner_status is latched: `ros2 topic echo --once /planner_status` after a call shows its outcome."""
        launcher, recorder = system
        with explain(launcher):
            _, status, _ = call(recorder, plan_request(VALVE))
            late = Recorder(recorder.context, "late_status_subscriber")
            try:
                late.record(DiagnosticStatus, "planner_status", LATCHED)
                message = wait_until(lambda: late.last("planner_status"), 30.0, what="the latched planner_status")
                assert status_of(message)["request"] == status["request"]
                assert "inside obstacle 'valve'" in message.message
            finally:
                late.close()

    def test_floating_point_parameter_set_with_an_integer_stays_floating_point(self, system):
        """`ros2 param set /planner time_limit 40` sends an integer; the parameter stays a double."""
        from rcl_interfaces.msg import ParameterType
        from rclpy.parameter_client import AsyncParameterClient
        launcher, recorder = system
        with explain(launcher):
            client = AsyncParameterClient(recorder.node, "planner")
            assert client.wait_for_services(timeout_sec=30)
            future = client.get_parameters(["time_limit"])
            wait_until(future.done, 30.0, what="get time_limit")
            original = future.result().values[0]
            assert original.type == ParameterType.PARAMETER_DOUBLE
            try:
                future = client.set_parameters([Parameter("time_limit", value=40)])
                wait_until(future.done, 30.0, what="set time_limit 40")
                assert future.result().results[0].successful
                future = client.get_parameters(["time_limit"])
                wait_until(future.done, 30.0, what="get time_limit")
                value = future.result().values[0]
                assert value.type == ParameterType.PARAMETER_DOUBLE and value.double_value == 40.0
            finally:
                future = client.set_parameters([Parameter("time_limit", value=original.double_value)])
                wait_until(future.done, 30.0, what="restore time_limit")

    def test_bad_requests_and_busy(self, system):
        launcher, recorder = system
        with explain(launcher):
            for what, request, reason in bad_cases()[:7]:
                response, status, _ = call(recorder, request)
                assert not response.plan.poses and reason in status["reason"], (what, status)
            client = recorder.node.create_client(GetPlan, "plan")
            try:
                assert client.wait_for_service(timeout_sec=30)
                # Two requests back to back through one client (delivered in order): whichever the planner takes
                # first is served, the other is answered busy at once, before the plan (a search of seconds).
                sent = time.perf_counter()
                answered = {}
                futures = {"far": client.call_async(plan_request(FAR_GOAL)),
                           "near": client.call_async(plan_request(NEAR_GOAL))}
                for name, future in futures.items():
                    future.add_done_callback(lambda _, name=name: answered.setdefault(name, time.perf_counter()))
                wait_until(lambda: len(answered) == 2, 90.0, what="both responses")
                planned = {name: bool(f.result().plan.poses) for name, f in futures.items()}
                assert sorted(planned.values()) == [False, True], planned     # one planned, the other busy
                busy, served = sorted(planned, key=planned.get)
                assert answered[busy] < answered[served]
                planner_status_after(recorder, sent, outcome="busy")
            finally:
                recorder.node.destroy_client(client)
            response, status, _ = call(recorder, plan_request(NEAR_GOAL))
            assert response.plan.poses, status
            launcher.check_alive()
