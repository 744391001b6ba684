"""What every node of the package shares: parameter declaration, the scenario parameters, QoS profiles,
the executable's main loop (executor choice, clean shutdown), companion nodes spun by threads of their own and
the one-goal-at-a-time policy of the action servers."""
from __future__ import annotations

import os
import signal
import sys
import threading

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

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

EXECUTORS = ("events", "single_threaded", "multi_threaded")


class NodeConfigError(ValueError):
    """A parameter value the node cannot run with; the executable exits with status 2."""


def declare(node, name: str, default, description: str, read_only: bool = True):
    """Declare a parameter and return its value.

    Floating-point parameters also accept integers (`-p rate:=500` gives an integer), converted to float;
    any other type is a NodeConfigError."""
    numeric = isinstance(default, float) or (isinstance(default, list) and default and isinstance(default[0], float))
    if numeric:
        _keep_floating_point(node, name)
    descriptor = ParameterDescriptor(description=description, read_only=read_only, dynamic_typing=bool(numeric))
    value = node.declare_parameter(name, default, descriptor).value
    if not numeric:
        return value
    try:
        if isinstance(default, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError
            return float(value)
        if isinstance(value, (str, bytes, bool)) or any(isinstance(x, bool) for x in value):
            raise TypeError
        return [float(x) for x in value]
    except (TypeError, ValueError):
        kind = "a number" if isinstance(default, float) else "a list of numbers"
        raise NodeConfigError(f"parameter {name!r} must be {kind}, "
                              f"got {value!r}") from None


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


def _as_floating_point(parameter: Parameter, names: set) -> Parameter:
    if parameter.name not in names:
        return parameter
    if parameter.type_ == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    if parameter.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in parameter.value])
    return parameter


def declare_scenario(node) -> None:
    declare(node, "scenario", "pipe", "shipped scenario name (config/scenarios/NAME.yaml)")
    declare(node, "scenario_file", "", "path of a scenario YAML file; overrides `scenario` when not empty")
    declare(node, "executor", "events",
            f"executor of the executable's main: {', '.join(EXECUTORS)} (events = rclpy's EventsExecutor)")


def load_scenario_parameters(node):
    """The scenario named by the node's `scenario` / `scenario_file` parameters."""
    from aerial_cap_planner.core.config import ConfigError
    from aerial_cap_planner.core.scene.scenario import load_scenario
    path = node.get_parameter("scenario_file").value
    name = node.get_parameter("scenario").value
    try:
        return load_scenario(path=path) if path else load_scenario(name)
    except (ConfigError, OSError) as exc:
        raise NodeConfigError(f"invalid scenario: {exc}") from exc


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


class CompanionNode:
    """A node in the same context as its owner, spun by an executor of its own on a daemon thread, so that
    blocking callbacks there (a search, an execution being followed) never block the owner's executor."""

    def __init__(self, owner, suffix: str, threads: int = 1, namespace: str | None = None):
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        self.context = owner.context
        self.logger = owner.get_logger()
        ns = owner.get_namespace() if namespace is None else namespace
        self.node = Node(f"{owner.get_name()}_{suffix}", namespace=ns, context=self.context,
                         use_global_arguments=False, start_parameter_services=False,
                         parameter_overrides=[Parameter("use_sim_time", value=False)])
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
    rejected. `on_goal` is the server's goal_callback; `serving(execute)` wraps its execute_callback."""

    def __init__(self, logger, action: str):
        self.logger = logger
        self.action = action
        self._lock = threading.Lock()
        self._active = False

    def on_goal(self, goal_request):
        from rclpy.action import GoalResponse
        with self._lock:
            if self._active:
                self.logger.warning(f"{self.action} goal rejected: another goal is being served")
                return GoalResponse.REJECT
            self._active = True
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
                    self._active = False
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
