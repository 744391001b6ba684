"""Helpers of the ROS tests: the environment every node process gets, node processes that are always stopped,
a recorder node, spin-until and small message builders.

Every process started here inherits ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and this session's ROS_DOMAIN_ID
(conftest.py sets both); `ros_env` refuses to start anything without them.
"""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
PARAMS = REPO / "config" / "params"


def ros_env(extra: dict | None = None) -> dict:
    env = dict(os.environ)
    if env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST" or not env.get("ROS_DOMAIN_ID"):
        raise RuntimeError("ROS tests need ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID (conftest.py)")
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra or {})
    return env


class NodeProcess:
    """A node executable in its own process group, logging to a file; `stop()` always ends it."""

    def __init__(self, executable: str, log_dir: Path, params_file: Path | None = None, parameters: dict | None = None,
                 name: str | None = None):
        self.executable = executable
        self.name = name or executable
        args = [str(BIN / executable), "--ros-args"]
        if params_file is not None:
            args += ["--params-file", str(params_file)]
        for key, value in (parameters or {}).items():
            args += ["-p", f"{key}:={value}"]
        self.log_path = Path(log_dir) / f"{self.name}.log"
        self._log = open(self.log_path, "ab")
        self.process = subprocess.Popen(args, env=ros_env(), stdout=self._log, stderr=subprocess.STDOUT,
                                        start_new_session=True, cwd=str(REPO))

    @property
    def pid(self) -> int:
        return self.process.pid

    def alive(self) -> bool:
        return self.process.poll() is None

    def log(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT (the node shuts down cleanly), then SIGTERM, then SIGKILL to its process group."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if self.process.poll() is not None:
                break
            try:
                os.killpg(self.process.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.process.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                continue
        self._log.close()
        return self.process.returncode

    def kill(self) -> None:
        """Abrupt end (SIGKILL), as a crash would."""
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.process.wait(timeout=10)


class Processes:
    """Starts node processes and stops every one of them at the end (a pytest fixture yields one)."""

    def __init__(self, log_dir: Path):
        self.log_dir = Path(log_dir)
        self.started: list[NodeProcess] = []

    def start(self, executable: str, parameters: dict | None = None, name: str | None = None,
              params_file: bool = True) -> NodeProcess:
        default = PARAMS / f"{executable}.yaml"
        process = NodeProcess(executable, self.log_dir, default if params_file else None, parameters,
                              name or f"{executable}-{len(self.started)}")
        self.started.append(process)
        return process

    def stop_all(self) -> None:
        for process in reversed(self.started):
            process.stop()

    def logs(self) -> str:
        return "\n".join(f"----- {p.name} (pid {p.pid}, rc {p.process.poll()})\n{p.log()[-6000:]}"
                         for p in self.started)

    @contextlib.contextmanager
    def explain(self):
        """Append the node processes' logs to any assertion failing inside the block."""
        try:
            yield
        except AssertionError as exc:
            raise AssertionError(f"{exc}\n{self.logs()}") from None


# ------------------------------------------------------------------------------------------------ in-process ROS
class ExecutorThread:
    """Spins some nodes with one executor in a background thread (spin_once in a loop, so that it stops)."""

    def __init__(self, context, nodes, kind: str = "single_threaded"):
        import rclpy
        from aerial_cap_planner.ros.node_runtime import make_executor
        self.rclpy = rclpy
        self.context = context
        if kind == "single_threaded":
            from rclpy.executors import SingleThreadedExecutor
            self.executor = SingleThreadedExecutor(context=context)
        else:
            self.executor = make_executor(kind)
        for node in nodes:
            self.executor.add_node(node)
        self._stop = threading.Event()
        self.error = None
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop.is_set() and self.rclpy.ok(context=self.context):
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception as exc:  # noqa: BLE001
                if self._stop.is_set() or not self.rclpy.ok(context=self.context):
                    return
                self.error = exc
                raise

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=10)
        try:
            self.executor.shutdown(timeout_sec=1)
        except Exception:  # noqa: BLE001
            pass


class Recorder:
    """A test node recording (wall time, message) per topic, spun by its own executor thread."""

    def __init__(self, context, name: str = "test_recorder"):
        from rclpy.node import Node
        self.context = context
        self.node = Node(name, context=context)
        self.messages = defaultdict(list)
        self.lock = threading.Lock()
        self.spinner = ExecutorThread(context, [self.node])

    def record(self, msg_type, topic: str, qos=None, keep: int = 20000):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        qos = qos or QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)

        def store(msg, topic=topic):
            with self.lock:
                records = self.messages[topic]
                records.append((time.perf_counter(), msg))
                if len(records) > keep:
                    del records[: len(records) - keep]
        return self.node.create_subscription(msg_type, topic, store, qos)

    def get(self, topic: str, since: float = -np.inf) -> list:
        with self.lock:
            return [r for r in self.messages[topic] if r[0] >= since]

    def last(self, topic: str):
        with self.lock:
            return self.messages[topic][-1][1] if self.messages[topic] else None

    def publisher(self, msg_type, topic: str, qos=10):
        return self.node.create_publisher(msg_type, topic, qos)

    def call(self, srv_type, name: str, request, timeout: float = 30.0):
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise AssertionError(f"service {name} not available after {timeout:.0f} s")
            future = client.call_async(request)
            wait_until(future.done, timeout, what=f"the response of {name}")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self):
        self.spinner.stop()
        self.node.destroy_node()


def wait_until(predicate, timeout: float, period: float = 0.02, what: str = "condition", step=None):
    """Poll `predicate` until it returns a truthy value (returned) or raise AssertionError after `timeout` s;
    between polls sleep `period` s, or call `step()` instead when given."""
    deadline = time.perf_counter() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.perf_counter() > deadline:
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
        if step is None:
            time.sleep(period)
        else:
            step()


def publish_until(publisher, message, recorder, topic: str, predicate, timeout: float, what: str = "condition"):
    """Publish `message`, then wait on the next `topic` message the recorder receives and publish it again while
    `predicate()` does not hold (a best-effort subscription may lose one); returns its value, as wait_until."""
    def next_message_then_resend():
        since = time.perf_counter()
        wait_until(lambda: recorder.get(topic, since), timeout, what=f"the next {topic} message")
        if not predicate():
            publisher.publish(message)
    publisher.publish(message)
    return wait_until(predicate, timeout, what=what, step=next_message_then_resend)


def spin_until(executor, predicate, timeout: float, what: str = "condition"):
    """Spin `executor` in this thread until `predicate()` holds (returned) or raise after `timeout` s."""
    return wait_until(predicate, timeout, what=what, step=lambda: executor.spin_once(timeout_sec=0.02))


def stop_in_process(recorder, spinners, nodes) -> None:
    """Tear down an in-process test system: the recorder, the spinning threads, then the nodes."""
    recorder.close()
    for spinner in spinners:
        spinner.stop()
    for node in nodes:
        node.close()
        node.destroy_node()


def wait_for_subscribers(publisher, count: int = 1, timeout: float = 30.0):
    wait_until(lambda: publisher.get_subscription_count() >= count, timeout,
               what=f"{count} subscriber(s) of {publisher.topic_name}")


# ------------------------------------------------------------------------------------------------ messages
def seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def tip_position(pose_msg) -> np.ndarray:
    p = pose_msg.pose.position
    return np.array([p.x, p.y, p.z])


def status_of(msg) -> dict:
    values = {kv.key: kv.value for kv in msg.values}
    values["message"] = msg.message
    return values


def latest_status(recorder, topic: str) -> dict:
    """The values of the last DiagnosticStatus recorded on `topic`; {} before the first one (for wait_until)."""
    msg = recorder.last(topic)
    return status_of(msg) if msg is not None else {}


def rate_over(records: list, window: float) -> float:
    """Messages per wall-clock second over the last `window` s of (wall, msg) records."""
    if len(records) < 2:
        return 0.0
    end = records[-1][0]
    inside = [r for r in records if r[0] >= end - window]
    span = inside[-1][0] - inside[0][0]
    return (len(inside) - 1) / span if span > 0 else 0.0


# ------------------------------------------------------------------------------------------------ references
def surface_move(loop, tip: np.ndarray, displacement, hover: float, duration: float, settle: float, dt: float = 0.01):
    """Core reference: hold at the surface point of `tip`, minimum-jerk move by `displacement` (surface
    coordinates), hold (core TaskSpace + hover_then_move), sampled every dt."""
    from aerial_cap_planner.core.planning.task_space import hover_then_move
    x0 = loop.search_point(np.asarray(tip, dtype=float))
    return hover_then_move(loop.task_space, x0, x0 + np.asarray(displacement, dtype=float), hover, duration, dt=dt,
                           settle=settle)


def executed_error(poses: list, reference, origin: float, margin: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """(stamps, |p_tip - p_ref(stamp)|) for the end_effector_pose records within the reference (+ margin)."""
    rows = [(seconds(m.header.stamp), tip_position(m)) for _, m in poses]
    rows = [(t, p) for t, p in rows if origin - margin <= t <= origin + reference.t[-1] + margin]
    if not rows:
        return np.zeros(0), np.zeros(0)
    t = np.array([r[0] for r in rows])
    p = np.array([r[1] for r in rows])
    y = reference.interpolate(t - origin)[0][:, :3]
    return t, np.linalg.norm(p - y, axis=1)


def plain_reference_msg(reference, task, stamp: float = 0.0, stride: int = 1, position=None):
    """conversions.reference_to_msg written the plain way (keyword-constructed messages), the oracle its faster
    field-assigning build is compared with."""
    import math

    from geometry_msgs.msg import Quaternion, Transform, Twist, Vector3
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    from aerial_cap_planner.ros import conversions as C

    idx = np.arange(0, reference.t.shape[0], max(1, int(stride)))
    if idx[-1] != reference.t.shape[0] - 1:
        idx = np.append(idx, reference.t.shape[0] - 1)
    t = reference.t[idx] - reference.t[0]
    y, yd, ydd = reference.y[idx], reference.yd[idx], reference.ydd[idx]
    tip = task.slice("tip_position")
    n = idx.shape[0]
    if task.has("tip_pointing"):
        s = task.slice("tip_pointing")
        quat, omega, alpha = C.angular_from_pointing(y[:, s], yd[:, s], ydd[:, s])
    else:
        quat, omega, alpha = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))
    base = [name for name in ("base_height", "base_yaw") if task.has(name)]
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = C.time_msg(stamp)
    msg.header.frame_id = C.WORLD_FRAME
    msg.joint_names = [C.TIP_JOINT] + ([C.BASE_JOINT] if base else [])
    xy = np.zeros(2) if position is None else np.asarray(position, dtype=float)[:2]
    for k in range(n):
        point = MultiDOFJointTrajectoryPoint()
        point.time_from_start = C.duration_msg(float(t[k]))
        point.transforms.append(Transform(translation=Vector3(x=float(y[k, tip][0]), y=float(y[k, tip][1]),
                                                              z=float(y[k, tip][2])),
                                          rotation=C.quaternion_msg(quat[k])))
        point.velocities.append(Twist(linear=C.vector3_msg(yd[k, tip]), angular=C.vector3_msg(omega[k])))
        point.accelerations.append(Twist(linear=C.vector3_msg(ydd[k, tip]), angular=C.vector3_msg(alpha[k])))
        if base:
            z = zd = zdd = psi = psid = psidd = 0.0
            if task.has("base_height"):
                s = task.slice("base_height").start
                z, zd, zdd = float(y[k, s]), float(yd[k, s]), float(ydd[k, s])
            if task.has("base_yaw"):
                s = task.slice("base_yaw").start
                psi, psid, psidd = float(y[k, s]), float(yd[k, s]), float(ydd[k, s])
            point.transforms.append(Transform(
                translation=Vector3(x=float(xy[0]), y=float(xy[1]), z=z),
                rotation=Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * psi), w=math.cos(0.5 * psi))))
            point.velocities.append(Twist(linear=Vector3(z=zd), angular=Vector3(z=psid)))
            point.accelerations.append(Twist(linear=Vector3(z=zdd), angular=Vector3(z=psidd)))
        msg.points.append(point)
    return msg
