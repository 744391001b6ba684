"""The client side of `aerial-cap demo` and `aerial-cap bench-ros`: a client node and the steps it goes through.

* `DemoClient` is an rclpy node spun in a background thread: it records the streams and reaches the planner and
  the controller two ways. `aerial-cap demo`: `plan_task_trajectory` (aerial_cap_interfaces/PlanTaskTrajectory:
  the task trajectory, predicted paths and statistics in the response), then the controller's
  `execute_task_trajectory` action (feedback printed as progress, a result). `aerial-cap bench-ros`: `plan`
  (nav_msgs/GetPlan), the latched `planned_trajectory` of that plan restamped and republished on
  `reference_trajectory`, and the controller's `finished` status.
* `compare_execution` aligns the executed `end_effector_pose` with the plan's predicted motion
  (`predicted_path`) in time.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from aerial_cap_planner.ros.launcher import DemoError, NodeLauncher


def _seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def _header_stamp(msg) -> float:
    """header.stamp of a message; of a MarkerArray, that of its first marker after the DELETEALL."""
    if hasattr(msg, "header"):
        return _seconds(msg.header.stamp)
    markers = [m for m in msg.markers if m.action != m.DELETEALL]
    return _seconds(markers[0].header.stamp) if markers else float("nan")


def _values(msg) -> dict:
    values = {kv.key: kv.value for kv in msg.values}
    values["message"] = msg.message
    values["level"] = int.from_bytes(msg.level, "little") if isinstance(msg.level, bytes) else int(msg.level)
    return values


class DemoClient:
    """A client node in its own rclpy context, spun by a background thread."""

    def __init__(self, name: str = "demo_client", record_state: bool = True, record=None):
        """record: a rosbag2 MCAP bag (ros/bag.py) written to that new directory with every message the client
        receives (the streams, statuses, latched topics, scene and robot description) and `record_reference`."""
        import rclpy
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions
        self.rclpy = rclpy
        self.context = rclpy.Context()
        # No rclpy signal handlers: Ctrl-C stays a KeyboardInterrupt of this program, which stops the nodes.
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(name, context=self.context)
        self.lock = threading.Lock()
        self.tip = []            # (wall, stamp, x, y, z)
        self.odom = []           # (stamp, x, y, z, qx, qy, qz, qw)
        self.joints = []         # (stamp, q_arm...)
        self.commands = []       # (stamp, u...) of actuator_commands_stamped
        self.status = {"controller_status": [], "simulator_status": [], "planner_status": []}   # (wall, values)
        self.latched = {"planned_trajectory": [], "predicted_path": [], "predicted_base_path": [], "planning_tree": []}
        self.bag = None
        self.record_state = record_state
        if record is not None:
            from aerial_cap_planner.ros.bag import BagWriter
            self.bag = BagWriter(record)
        self._record(record_state)
        self._create_caller(name)
        self._start_spinning()

    def _record(self, record_state: bool) -> None:
        """Subscriptions of the client node: streams, statuses, the planner's latched topics; the reference
        publisher."""
        from diagnostic_msgs.msg import DiagnosticStatus
        from geometry_msgs.msg import PoseStamped, Vector3Stamped
        from nav_msgs.msg import Odometry, Path as PathMsg
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray, String
        from trajectory_msgs.msg import MultiDOFJointTrajectory
        from visualization_msgs.msg import MarkerArray

        from aerial_cap_planner.ros.node_runtime import COMMAND, LATCHED
        # Recorded streams: best effort (matches any publisher) with a deep queue, so that a client starved of
        # CPU for a moment loses no samples.
        record = QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT)
        # The planner's status is latched: a transient-local subscription gets the last one even when it was
        # published before (`current state received`). Only a transient-local publisher matches it, so the
        # other statuses keep a volatile one.
        latched_status = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
        from aerial_cap_planner.ros.bag import recording_callback
        from aerial_cap_planner.ros.node_runtime import STREAM
        node = self.node
        status_qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)

        def subscribe(msg_type, topic, callback, qos, offered=STREAM):
            if self.bag is not None:         # recorded with the QoS its publisher offers, as received
                self.bag.add_topic(topic, msg_type, offered)
            callback, raw = recording_callback(self.bag, topic, msg_type, callback)
            node.create_subscription(msg_type, topic, callback, qos, raw=raw)
        subscribe(PoseStamped, "end_effector_pose", self._on_tip, record)
        if record_state:
            subscribe(Odometry, "odom", self._on_odom, record)
            subscribe(JointState, "joint_states", self._on_joints, record)
            subscribe(JointState, "actuator_commands_stamped", self._on_command, record)
        for topic in self.status:
            subscribe(DiagnosticStatus, topic, lambda m, t=topic: self._on_status(t, m),
                      latched_status if topic == "planner_status" else status_qos,
                      LATCHED if topic in ("planner_status", "controller_status") else STREAM)
        for topic, msg_type in (("planned_trajectory", MultiDOFJointTrajectory), ("predicted_path", PathMsg),
                                ("predicted_base_path", PathMsg), ("planning_tree", MarkerArray)):
            subscribe(msg_type, topic, lambda m, t=topic: self._on_latched(t, m), LATCHED, LATCHED)
        if self.bag is not None:
            # Recorded only: the plain command topic, the scene, the robot, the controller's tracking error.
            for msg_type, topic, qos in ((Float64MultiArray, "actuator_commands", record),
                                         (MarkerArray, "scene_markers", LATCHED),
                                         (String, "robot_description", LATCHED),
                                         (Vector3Stamped, "tracking_error", record)):
                subscribe(msg_type, topic, None, qos, LATCHED if qos is LATCHED else STREAM)
            self.bag.add_topic("reference_trajectory", MultiDOFJointTrajectory, COMMAND)
        self.reference_publisher = node.create_publisher(MultiDOFJointTrajectory, "reference_trajectory", COMMAND)

    def _create_caller(self, name: str) -> None:
        """The service client on a node and executor of its own: a response is never queued behind the
        recorded streams (what a plain client of the service would see)."""
        from aerial_cap_interfaces.srv import PlanTaskTrajectory
        from nav_msgs.srv import GetPlan
        from rclpy.node import Node

        from aerial_cap_planner.ros.task_execution import TaskExecutionClient
        self.GetPlan = GetPlan
        self.service_node = Node(f"{name}_caller", context=self.context)
        self.plan_client = self.service_node.create_client(GetPlan, "plan")
        self.PlanTaskTrajectory = PlanTaskTrajectory
        self.task_plan_client = self.service_node.create_client(PlanTaskTrajectory, "plan_task_trajectory")
        # The controller's action client: a node and thread of its own (`<name>_execution`).
        self.execution = TaskExecutionClient(self.node)
        self.requests_sent = 0
        self.streaming_after: float | None = None     # set by wait_ready

    def _start_spinning(self) -> None:
        from rclpy.executors import SingleThreadedExecutor
        self._stop = threading.Event()
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.service_executor = SingleThreadedExecutor(context=self.context)
        self.service_executor.add_node(self.service_node)
        self._threads = [threading.Thread(target=self._spin, args=(self.executor,), name="demo-client", daemon=True),
                         threading.Thread(target=self._spin, args=(self.service_executor,), name="demo-caller",
                                          daemon=True)]
        for thread in self._threads:
            thread.start()

    # -------------------------------------------------------------------------------- recording
    def _on_tip(self, msg):
        p = msg.pose.position
        with self.lock:
            self.tip.append((time.perf_counter(), _seconds(msg.header.stamp), p.x, p.y, p.z))

    def _on_odom(self, msg):
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        with self.lock:
            self.odom.append((_seconds(msg.header.stamp), p.x, p.y, p.z, o.x, o.y, o.z, o.w))

    def _on_joints(self, msg):
        with self.lock:
            self.joints.append((_seconds(msg.header.stamp), *msg.position))

    def _on_command(self, msg):
        with self.lock:
            self.commands.append((_seconds(msg.header.stamp), *msg.effort))

    def _on_status(self, topic, msg):
        with self.lock:
            self.status[topic].append((time.perf_counter(), _values(msg)))

    def _on_latched(self, topic, msg):
        with self.lock:
            self.latched[topic].append((time.perf_counter(), msg))

    def record_reference(self, trajectory, origin: float) -> None:
        """Into the bag (if any): the reference as executed, on reference_trajectory with header.stamp = the
        origin the controller used (what a reference_trajectory message stamped with it means)."""
        if self.bag is None:
            return
        from copy import deepcopy

        from aerial_cap_planner.ros.conversions import time_msg
        message = deepcopy(trajectory)
        message.header.stamp = time_msg(origin)
        self.bag.write("reference_trajectory", message)

    def _spin(self, executor):
        while not self._stop.is_set() and self.rclpy.ok(context=self.context):
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutting down
                if self._stop.is_set():
                    return
                raise

    # -------------------------------------------------------------------------------- queries
    def statuses(self, topic: str, since: float = -np.inf, until: float = np.inf) -> list[dict]:
        with self.lock:
            return [v for w, v in self.status[topic] if since <= w <= until]

    def last_status(self, topic: str) -> dict | None:
        with self.lock:
            return self.status[topic][-1][1] if self.status[topic] else None

    def sim_now(self) -> float | None:
        """Simulated time of the latest tip pose (the simulator's clock)."""
        with self.lock:
            return self.tip[-1][1] if self.tip else None

    def tip_now(self) -> np.ndarray | None:
        with self.lock:
            return np.array(self.tip[-1][2:5]) if self.tip else None

    def latched_with_stamp(self, topic: str, stamp: float):
        """The latest message on a latched topic whose header.stamp is `stamp` (to 1 µs), or None."""
        with self.lock:
            for _, msg in reversed(self.latched[topic]):
                if abs(_header_stamp(msg) - stamp) < 1e-6:
                    return msg
        return None

    def streams_past(self, t: float) -> bool:
        """Every recorded stream (tip, and odom, joints, commands when recorded) has a message stamped after t:
        nothing stamped up to t is still to come (one publisher per stream, delivered in order)."""
        with self.lock:
            return all(rows and rows[-1][column] > t for rows, column in (
                (self.tip, 1), (self.odom, 0), (self.joints, 0), (self.commands, 0))
                if rows or (column == 0 and self.record_state))

    def arrays(self):
        with self.lock:
            return (np.array(self.tip, dtype=float).reshape(-1, 5), np.array(self.odom, dtype=float).reshape(-1, 8),
                    np.array(self.joints, dtype=float), np.array(self.commands, dtype=float))

    # -------------------------------------------------------------------------------- actions
    def call_plan(self, goal, start=None, tolerance: float = 0.0, frame: str = "world", task: bool = False,
                  time_limit: float = 0.0):
        """Send a plan request (start None: from the current state), `plan` or, with task=True,
        `plan_task_trajectory` (time_limit 0: the planner's); returns the rclpy Future."""
        request = (self.PlanTaskTrajectory if task else self.GetPlan).Request()
        if task:
            request.time_limit = float(time_limit)
        request.goal.header.frame_id = frame
        position = request.goal.pose.position
        position.x, position.y, position.z = (float(x) for x in goal)
        request.goal.pose.orientation.w = 1.0
        if start is not None:
            request.start.header.frame_id = "world"
            request.start.pose.position.x, request.start.pose.position.y, request.start.pose.position.z = (
                float(x) for x in start)
            request.start.pose.orientation.w = 1.0
        request.tolerance = float(tolerance)
        self.requests_sent += 1
        return (self.task_plan_client if task else self.plan_client).call_async(request)

    def close(self):
        self.execution.close()
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=5.0)
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.service_executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
            self.service_node.destroy_node()
        except Exception:  # noqa: BLE001
            pass
        self.rclpy.try_shutdown(context=self.context)
        if self.bag is not None:
            self.bag.close()


# ------------------------------------------------------------------------------------------------ steps
def wait_for(predicate, timeout: float, what: str, launcher: NodeLauncher | None = None, progress=None,
             every: float = 5.0, period: float = 0.02):
    """Poll predicate() until truthy (returned); DemoError after `timeout` s or when a node process died.
    `progress(elapsed)` is called every `every` s while waiting."""
    began = time.perf_counter()
    next_note = began + every
    while True:
        value = predicate()
        if value:
            return value
        if launcher is not None:
            launcher.check_alive()
        now = time.perf_counter()
        if now - began > timeout:
            raise DemoError(f"timed out after {timeout:.0f} s waiting for {what}")
        if progress is not None and now >= next_note:
            progress(now - began)
            next_note = now + every
        time.sleep(period)


def wait_ready(client: DemoClient, launcher: NodeLauncher, timeout: float, say) -> float:
    """Until the simulator streams, the controller reports, the plan service is up, and the planner has the
    current state and its search process ready (its latched planner_status says so); returns the wall time.
    `client.streaming_after` is the wall time until the streams alone were up (the search process may load
    its kernels a little longer)."""
    began = time.perf_counter()
    client.streaming_after = None

    def missing():
        out = []
        if client.sim_now() is None:
            out.append("end_effector_pose (simulator)")
        if client.last_status("controller_status") is None:
            out.append("controller_status (controller)")
        planner = client.last_status("planner_status") or {}
        if not client.plan_client.service_is_ready() or not client.task_plan_client.service_is_ready():
            out.append("the plan services (planner)")
        elif planner.get("current_state") != "received":
            out.append("the planner receiving the state")
        if not client.execution.server_is_ready():
            out.append("the execute_task_trajectory action (controller)")
        if not out and client.streaming_after is None:
            client.streaming_after = time.perf_counter() - began
        if planner.get("search_process") != "ready":
            out.append("the planner's search process (loading its kernels)")
        return out

    wait_for(lambda: not missing(), timeout, "the nodes", launcher,
             progress=lambda e: say(f"  ... {e:.0f} s, still waiting for {', '.join(missing())}"))
    return time.perf_counter() - began


def request_plan(client: DemoClient, launcher: NodeLauncher, goal, timeout: float, say, start=None,
                 frame: str = "world"):
    """Call `plan` and wait for the response; returns (response, response time [s], the planner_status of it)."""
    # (With this client the only one asking, its k-th request is the planner's k-th.)
    baseline = max(max((_request_id(s) for s in client.statuses("planner_status")), default=0), client.requests_sent)
    response, response_time = _wait_response(client.call_plan(goal, start, frame=frame), launcher, timeout, say)

    def status():
        # The planner numbers its requests and publishes one status for each (before the response): ours is the
        # first with a number above any seen before the request was sent.
        for s in client.statuses("planner_status"):
            if _request_id(s) > baseline:
                return s
        return None
    found = wait_for(status, 10.0, "the planner_status of the request", launcher)
    return response, response_time, found


def request_task_plan(client: DemoClient, launcher: NodeLauncher, goal, timeout: float, say,
                      time_limit: float = 0.0):
    """Call `plan_task_trajectory` from the current state; returns (response, response time [s])."""
    return _wait_response(client.call_plan(goal, task=True, time_limit=time_limit), launcher, timeout, say)


def _wait_response(future, launcher: NodeLauncher | None, timeout: float, say):
    """(response, s until it came) of a plan service call, with a note every 2 s; DemoError after `timeout`."""
    sent = time.perf_counter()
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    next_note = sent + 2.0
    while not done.wait(0.005):
        if launcher is not None:
            launcher.check_alive()
        now = time.perf_counter()
        if now - sent > timeout:
            raise DemoError(f"no response from the plan service within {timeout:.0f} s")
        if now >= next_note:
            say(f"  ... planning, {now - sent:.0f} s")
            next_note = now + 2.0
    return future.result(), time.perf_counter() - sent


def _request_id(status: dict) -> int:
    try:
        return int(status.get("request", 0))
    except ValueError:
        return 0


@dataclass
class Execution:
    """One plan executed through the controller: its time origin, duration and final controller status."""

    origin: float                 # simulated time the reference started (its header.stamp)
    shift: float                  # origin - the planner's origin (stamps of predicted/path move by this)
    duration: float
    final_status: dict
    wall_time: float
    message: object               # the MultiDOFJointTrajectory sent


def execute_plan(client: DemoClient, launcher: NodeLauncher, response, say, start_delay: float = 0.5,
                 timeout_margin: float = 60.0) -> Execution:
    """The client step of executing a plan: the latched planned_trajectory of this response (same header.stamp
    as the Path), restamped `start_delay` s ahead of the simulated clock, published on reference_trajectory;
    waits for the controller's `finished`."""
    planned_origin = _seconds(response.plan.header.stamp)
    message, origin, sent = _deliver(client, launcher, planned_origin, start_delay, say)
    duration = _seconds(message.points[-1].time_from_start)
    executing_at, origin = _wait_executing(client, launcher, origin, sent, say)

    def note(elapsed):
        s = client.last_status("controller_status") or {}
        say(f"  ... executing: {float(s.get('elapsed', 'nan')):.1f} / {duration:.1f} s, tracking error "
            f"{float(s.get('tracking_error', 'nan')) * 1000:.2f} mm")
    # `finished` of this reference: after its `executing` (an earlier execution's `finished` is repeated at
    # the status rate until then).
    _, final = wait_for(_controller_state(client, "finished", executing_at), duration * 5 + timeout_margin,
                        "the controller finishing the plan", launcher, progress=note, every=2.0)
    return Execution(origin, origin - planned_origin, duration, final, time.perf_counter() - sent, message)


def _deliver(client: DemoClient, launcher: NodeLauncher, planned_origin: float, start_delay: float, say):
    """The plan's latched planned_trajectory, restamped and published; (message, its origin, wall time sent)."""
    from aerial_cap_planner.ros.conversions import time_msg
    message = wait_for(lambda: client.latched_with_stamp("planned_trajectory", planned_origin), 10.0,
                       "planned_trajectory of the plan", launcher)
    wait_for(lambda: client.reference_publisher.get_subscription_count() > 0, 30.0,
             "the controller's reference_trajectory subscription", launcher)
    origin = client.sim_now() + start_delay
    message.header.stamp = time_msg(origin)
    sent = time.perf_counter()
    client.reference_publisher.publish(message)
    say(f"sent the plan to the controller: {len(message.points)} points, "
        f"{_seconds(message.points[-1].time_from_start):.2f} s, starting at t = {origin:.3f} s (simulated)")
    return message, origin, sent


def _controller_state(client: DemoClient, name: str, since: float):
    """Predicate: the first controller_status `name` received after `since` (wall): (wall, values); raises
    DemoError on a rejection (waiting for `executing`) or an abandoned execution (waiting for `finished`)."""
    def found():
        with client.lock:
            records = [(w, v) for w, v in client.status["controller_status"] if w >= since]
        for wall, s in records:
            if s["message"] == name:
                return wall, s
            if s["message"] == "rejected" and name == "executing":
                raise DemoError(f"the controller rejected the plan: {s.get('reason') or s.get('last_rejection')}")
            if s["message"] == "idle" and name == "finished":
                raise DemoError(f"the controller gave the execution up: {s.get('reason')} (CPU starved?)")
        return None
    return found


def _wait_executing(client: DemoClient, launcher: NodeLauncher, origin: float, sent: float, say):
    """Until the controller executes the reference; (wall time of that status, the origin it uses)."""
    executing_at, executing = wait_for(_controller_state(client, "executing", sent), 30.0,
                                       "the controller executing the plan", launcher)
    try:
        reported = float(executing.get("reference_origin", "nan"))
    except ValueError:
        reported = float("nan")
    # The controller starts on receipt when the stamp is already past (this client starved): align on its origin.
    # (reference_origin has 6 significant digits.)
    if np.isfinite(reported) and abs(reported - origin) > max(0.005, 1e-5 * abs(origin)):
        say(f"  note: the controller started at t = {reported:.3f} s, not at the stamp {origin:.3f} s")
        origin = reported
    return executing_at, origin


def execute_task_plan(client: DemoClient, trajectory, say, start_delay: float = 0.5, progress_every: float = 0.5,
                      lost_timeout: float = 5.0):
    """Execute a PlanTaskTrajectory response's trajectory through `execute_task_trajectory`: restamped
    `start_delay` s ahead of the simulated clock, the action's feedback printed as progress (every
    `progress_every` s of wall clock and at the end); DemoError unless the result is SUCCESS.
    (Execution, ExecutionResult, feedback arrival times [wall s])."""
    from aerial_cap_planner.ros.conversions import time_msg
    planned_origin = _seconds(trajectory.header.stamp)
    duration = _seconds(trajectory.points[-1].time_from_start)
    trajectory.header.stamp = time_msg(client.sim_now() + start_delay)
    say(f"executing through execute_task_trajectory: {len(trajectory.points)} points, {duration:.2f} s")
    arrivals = []
    shown = {"at": -np.inf}

    def on_feedback(fb):
        now = time.perf_counter()
        arrivals.append(now)
        if now - shown["at"] >= progress_every:
            shown["at"] = now
            say(f"  ... {fb.state} {100 * fb.fraction:5.1f} % ({fb.time_from_start:5.2f} / {fb.duration:.2f} s), "
                f"tracking error {fb.tracking_error * 1000:.2f} mm (max {fb.max_tracking_error * 1000:.2f} mm)")
    sent = time.perf_counter()
    result = client.execution.execute(trajectory, feedback=on_feedback, lost_timeout=lost_timeout)
    wall = time.perf_counter() - sent
    from aerial_cap_interfaces.msg import ErrorCode
    if result.code != ErrorCode.SUCCESS:
        raise DemoError(f"the execution failed: {result.name}: {result.message}")
    say(f"  ... done: {result.message} ({result.feedbacks} feedback messages in {wall:.1f} s)")
    final = client.last_status("controller_status") or {}
    return (Execution(result.origin, result.origin - planned_origin, duration, final, wall, trajectory), result,
            arrivals)


def compare_execution(client: DemoClient, predicted_msg, execution: Execution) -> dict:
    """Executed tip (end_effector_pose) versus the predicted tip frame (predicted_path, shifted to the
    execution's origin) at the executed stamps within the predicted motion's time span."""
    from aerial_cap_planner.ros.tracking import NoExecutionData, compare_tip
    tip, _, _, _ = client.arrays()
    try:
        return compare_tip(tip, predicted_msg, execution.shift)
    except NoExecutionData as exc:
        raise DemoError(str(exc)) from None


def compare_at_predicted_instants(client: DemoClient, predicted_msg, execution: Execution) -> dict:
    """Executed versus predicted tip where an executed pose and a predicted sample (every 10 ms) are at the same
    instant of the motion: no interpolation of the prediction in between (which alone errs by ~0.01 mm at the
    pipe's speeds). In lockstep the executed states are the predicted ones there (to rounding)."""
    from aerial_cap_planner.ros.conversions import path_arrays
    t_pred, p_pred, _ = path_arrays(predicted_msg)
    t_pred = t_pred + execution.shift
    tip, _, _, _ = client.arrays()
    index = np.clip(np.searchsorted(tip[:, 1], t_pred), 0, tip.shape[0] - 1)
    same = np.abs(tip[index, 1] - t_pred) < 1e-6
    error = np.linalg.norm(tip[index[same], 2:5] - p_pred[same], axis=1)
    return {"samples": int(error.size), "max_m": float(error.max()) if error.size else float("nan"),
            "rms_m": float(np.sqrt(np.mean(error ** 2))) if error.size else float("nan")}


def real_time_factor(client: DemoClient, since: float, until: float) -> dict:
    """Simulated seconds per wall second from the tip stream over [since, until] (wall), and the simulator's
    own 1 s windows reported in that interval."""
    tip, _, _, _ = client.arrays()
    rows = tip[(tip[:, 0] >= since) & (tip[:, 0] <= until)]
    overall = float((rows[-1, 1] - rows[0, 1]) / (rows[-1, 0] - rows[0, 0])) if rows.shape[0] > 2 else float("nan")
    windows = []
    for s in client.statuses("simulator_status", since, until):
        try:
            value = float(s.get("real_time_factor", "nan"))
        except ValueError:
            continue
        if np.isfinite(value):
            windows.append(value)
    return {"overall": overall, "window_min": float(min(windows)) if windows else float("nan"),
            "window_mean": float(np.mean(windows)) if windows else float("nan"), "windows": len(windows),
            "steps_dropped": (client.last_status("simulator_status") or {}).get("steps_dropped")}
