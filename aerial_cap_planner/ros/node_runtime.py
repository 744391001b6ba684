"""What every node of the package shares: the ROS side of the parameter declarations (core/parameters.py),
the scenario parameters, QoS profiles, the executable's main loop (executor choice, clean shutdown), companion
nodes spun by threads of their own and the one-goal-at-a-time policy of the action servers."""
from __future__ import annotations

import os
import signal
import sys
import threading
import time

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.parameter import Parameter as RosParameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from aerial_cap_planner.core.parameters import Parameter, ParameterError, declared
from aerial_cap_planner.ros.parameters import EXECUTORS, ScenarioParameters

# Published once and kept for late joiners (robot_description, scene_markers).
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Publishers of streams: reliable and volatile, so that both reliable and best-effort subscribers match.
STREAM = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
# Subscriptions to high-rate streams where only the latest sample matters.
LATEST = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT,
                    durability=DurabilityPolicy.VOLATILE)
# Actuator commands: best effort (any publisher matches) but queued, so that every command is checked (and a
# rejected one counted) in order; the last one received is the one in force.
QUEUED = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT,
                    durability=DurabilityPolicy.VOLATILE)
# Commands that must not be lost or replayed: reliable, volatile (a restarted node never receives old ones).
COMMAND = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)


class NodeConfigError(ValueError):
    """A parameter value the node cannot run with; the executable exits with status 2."""


def declare_parameters(node, parameters: tuple[Parameter, ...], read_only: bool = True) -> dict:
    """Declare the parameters on the node (description with unit and check) and return {name: checked value}.

    Floating-point parameters also accept integers (`-p rate:=500` gives an integer), converted to float; a value
    of another type or outside its check is a NodeConfigError naming the parameter and the reason."""
    out = {}
    for p in parameters:
        numeric = isinstance(p.default, float) or (isinstance(p.default, (list, tuple)) and p.default
                                                   and isinstance(p.default[0], float))
        default = list(p.default) if isinstance(p.default, tuple) else p.default
        if numeric:
            _keep_floating_point(node, p.name)
        descriptor = ParameterDescriptor(description=p.description(), read_only=read_only,
                                         dynamic_typing=bool(numeric))
        try:
            value = node.declare_parameter(p.name, default, descriptor).value
        except ParameterException as exc:          # rclpy: a statically typed parameter given another type
            raise NodeConfigError(f"parameter {p.name!r}: {exc}") from None
        try:
            out[p.name] = p.convert(tuple(value) if isinstance(p.default, tuple) else value)
        except ParameterError as exc:
            raise NodeConfigError(f"parameter {exc}") from None
    return out


def check_changes(parameters: tuple[Parameter, ...], changes) -> SetParametersResult:
    """The answer of an on-set-parameters callback: refused with the reason when a change fails its check."""
    by_name = {p.name: p for p in parameters}
    for change in changes:
        if change.name in by_name:
            problem = by_name[change.name].problem(change.value)
            if problem:
                return SetParametersResult(successful=False, reason=problem)
    return SetParametersResult(successful=True)


def _keep_floating_point(node, name: str) -> None:
    """Integers given to the floating-point parameter `name` are stored as doubles, at declaration (`-p
    rate:=500`) and at run time (`ros2 param set /planner time_limit 40`, which sends an integer): rclpy would
    otherwise change the parameter's type to integer. The node's first floating-point parameter installs one
    pre-set callback that converts every parameter named so far."""
    names = getattr(node, "_floating_point_parameters", None)
    if names is None:
        names = node._floating_point_parameters = set()
        node.add_pre_set_parameters_callback(lambda params: [_as_floating_point(p, names) for p in params])
    names.add(name)
    # declare_parameter takes an override as it is (no pre-set callback): convert it first. rclpy keeps the
    # overrides in this dict (rclpy 7.1); without it the value is still returned as a float by declare().
    overrides = getattr(node, "_parameter_overrides", None)
    if isinstance(overrides, dict) and name in overrides:
        overrides[name] = _as_floating_point(overrides[name], names)


def _as_floating_point(parameter: RosParameter, names: set) -> RosParameter:
    if parameter.name not in names:
        return parameter
    if parameter.type_ == RosParameter.Type.INTEGER:
        return RosParameter(parameter.name, RosParameter.Type.DOUBLE, float(parameter.value))
    if parameter.type_ == RosParameter.Type.INTEGER_ARRAY:
        return RosParameter(parameter.name, RosParameter.Type.DOUBLE_ARRAY, [float(x) for x in parameter.value])
    return parameter


def declare_scenario(node) -> None:
    declare_parameters(node, declared(ScenarioParameters))


def load_scenario_parameters(node):
    """The scenario named by the node's `scenario` / `scenario_file` parameters, with its `clearance` in force."""
    from aerial_cap_planner.core.config import ConfigError
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from dataclasses import replace
    path = node.get_parameter("scenario_file").value
    name = node.get_parameter("scenario").value
    clearance = float(node.get_parameter("clearance").value)
    try:
        scenario = load_scenario(path=path) if path else load_scenario(name)
    except (ConfigError, OSError) as exc:
        raise NodeConfigError(f"invalid scenario: {exc}") from exc
    return scenario if clearance < 0 else replace(scenario, clearance=clearance)


def make_executor(kind: str):
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if kind == "single_threaded":
        return SingleThreadedExecutor()
    if kind == "multi_threaded":
        return MultiThreadedExecutor(num_threads=2)
    raise NodeConfigError(f"executor must be one of {', '.join(EXECUTORS)}, got {kind!r}")


def run(node_class, args=None) -> int:
    """Create the node, spin it until shutdown (Ctrl-C / SIGTERM), clean up. Exit status 2 on bad parameters.

    Without ROS_AUTOMATIC_DISCOVERY_RANGE in the environment the executables use LOCALHOST (no DDS multicast off
    the machine); set it explicitly (e.g. SUBNET) to reach other hosts."""
    if not os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"):
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        print("ROS_AUTOMATIC_DISCOVERY_RANGE unset: using LOCALHOST", file=sys.stderr)
    # rclpy's own handlers shut the context down on SIGINT/SIGTERM and then call the previous Python handler;
    # a quiet one instead of KeyboardInterrupt lets the callback running at that moment finish normally.
    signal.signal(signal.SIGINT, lambda signum, frame: None)
    rclpy.init(args=args)
    node = None
    status = 0
    try:
        node = node_class()
        executor = make_executor(node.get_parameter("executor").value)
        executor.add_node(node)
        # spin_once in a loop rather than spin(): rclpy's EventsExecutor.spin() does not return when the
        # context is shut down (SIGINT/SIGTERM) and keeps a core busy (measured with rclpy 7.1.6).
        while rclpy.ok(context=node.context):
            try:
                executor.spin_once(timeout_sec=0.1)
            except Exception:
                # A SIGINT/SIGTERM shuts the context down from the signal handler; a callback running at that
                # moment then fails to publish ("publisher's context is invalid"). That is a clean stop.
                if rclpy.ok(context=node.context):
                    raise
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except NodeConfigError as exc:
        print(f"{getattr(node_class, 'NODE_NAME', 'node')}: {exc}", file=sys.stderr)
        status = 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return status


class InputWatchdog:
    """Warns, on the wall clock, when a node has received none of its input streams for `silence` seconds since
    it started or since the last one, naming how many publishers of each topic its graph shows: a node on the
    simulated clock otherwise falls silent with its timers when /clock does not arrive (wrong ROS_DOMAIN_ID,
    simulator not running, or a middleware that did not connect a restarted process)."""

    def __init__(self, node, topics: tuple[str, ...], silence: float = 10.0):
        self._node = node
        self._topics = topics
        self._silence = silence
        self._last = time.monotonic()
        self._warned = False
        node.create_timer(min(1.0, silence / 2.0), self._check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def received(self) -> None:
        """An input arrived (cheap: called from the input callbacks)."""
        self._last = time.monotonic()
        if self._warned:
            self._warned = False
            self._node.get_logger().info("inputs arriving again")

    def _check(self) -> None:
        quiet = time.monotonic() - self._last
        if quiet < self._silence or self._warned:
            return
        self._warned = True
        seen = ", ".join(f"{t}: {self._node.count_publishers(t)}" for t in self._topics)
        self._node.get_logger().warning(
            f"no input for {quiet:.0f} s of wall clock (publishers seen: {seen}); is the simulator running with "
            f"this ROS_DOMAIN_ID ({os.environ.get('ROS_DOMAIN_ID', 'unset')})?")


class CompanionNode:
    """A node in the same context as its owner, spun by an executor of its own on a daemon thread, so that
    blocking callbacks there (a search, an execution being followed) never block the owner's executor."""

    def __init__(self, owner, suffix: str, threads: int = 1, namespace: str | None = None):
        from rclpy.node import Node
        from rclpy.parameter import Parameter as RosParameter
        self.context = owner.context
        self.logger = owner.get_logger()
        ns = owner.get_namespace() if namespace is None else namespace
        self.node = Node(f"{owner.get_name()}_{suffix}", namespace=ns, context=self.context,
                         use_global_arguments=False, start_parameter_services=False,
                         parameter_overrides=[RosParameter("use_sim_time", value=False)])
        self.executor = (SingleThreadedExecutor(context=self.context) if threads == 1
                         else MultiThreadedExecutor(num_threads=threads, context=self.context))
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name=self.node.get_name(), daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and rclpy.ok(context=self.context):
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception as exc:  # noqa: BLE001 - the callbacks catch everything; this is shutdown
                if self._stop.is_set() or not rclpy.ok(context=self.context):
                    return
                self.logger.error(f"{self.node.get_name()} executor: {exc!r}")

    def close(self, *entities) -> None:
        """Stop the thread, destroy `entities` (action servers / clients on the node), then the node."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        for entity in entities:
            try:
                entity.destroy()
            except Exception:  # noqa: BLE001 - the context may be shut down already
                pass
        try:
            self.executor.shutdown(timeout_sec=1.0)
        except Exception:  # noqa: BLE001
            pass
        self.node.destroy_node()


class OneGoalAtATime:
    """Goal policy of an action server: a goal arriving while another one is accepted and not finished is
    rejected, unless `replaceable()` says the one being served may be taken over (its execute callback then ends
    it). `on_goal` is the server's goal_callback; `serving(execute)` wraps its execute_callback."""

    def __init__(self, logger, action: str, replaceable=None):
        self.logger = logger
        self.action = action
        self._replaceable = replaceable or (lambda: False)
        self._lock = threading.Lock()
        self._active = 0

    def on_goal(self, goal_request):
        from rclpy.action import GoalResponse
        with self._lock:
            if self._active and not self._replaceable():
                self.logger.warning(f"{self.action} goal rejected: another goal is being served")
                return GoalResponse.REJECT
            self._active += 1
        return GoalResponse.ACCEPT

    def serving(self, execute, on_error):
        """execute_callback: execute(goal_handle); on an exception on_error(goal_handle, exc) gives the result."""
        def callback(goal_handle):
            try:
                return execute(goal_handle)
            except Exception as exc:  # noqa: BLE001 - a result in every case
                self.logger.error(f"{self.action}: {exc!r}")
                return on_error(goal_handle, exc)
            finally:
                with self._lock:
                    self._active -= 1
        return callback


def call_on_executor(executor, fn, *args, timeout: float = 30.0, **kwargs):
    """fn(*args, **kwargs) run by `executor`'s spinning thread; its return value. TimeoutError after `timeout` s.

    For rclpy's ActionClient: send_goal_async / get_result_async / cancel_goal_async register their pending
    request only after sending it, without a lock, so a response taken by the spinning thread in between is
    dropped ("Ignoring unexpected goal response", measured with rclpy 7.1.6 on a loaded machine) and the caller
    waits forever. Called on the spinning thread itself there is no such window."""
    task = executor.create_task(fn, *args, **kwargs)
    done = threading.Event()
    task.add_done_callback(lambda _: done.set())
    if not done.wait(timeout):
        raise TimeoutError(f"{getattr(fn, '__name__', fn)} did not run within {timeout:g} s")
    return task.result()
