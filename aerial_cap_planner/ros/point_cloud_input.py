"""The planner node's point-cloud input: sensor_msgs/PointCloud2 into the live scene as one OcTree object.

Parameters `point_cloud_*` (ros/parameters.py PointCloudSettings; empty `point_cloud_topic`: off). A cloud in
`world` (or an empty frame) is taken as it is, the sensor's origin (for `point_cloud_max_range`) the vehicle's
position; a cloud in `base_link` (the vehicle's body frame) is placed with the vehicle's pose at the cloud's stamp
(the recorded odom + joint_states nearest the stamp, at most `point_cloud_state_tolerance` from it), the origin
the body frame's. Any other frame is refused (UNKNOWN_FRAME). The robot at that same state is the self filter's
(core/scene/point_cloud.py). The occupancy replaces the scene object `point_cloud` (ADD; an empty occupancy
REMOVEs it), without the robot check: the self filter keeps the robot's own points out, and what is left near the
robot is a real obstacle.

QoS: depth 1, reliability `point_cloud_reliability` (reliable by default: a best-effort sample of a large cloud is
fragmented and lost whole when one fragment is, so clouds of a million points and more published by another
process never arrived; a publisher whose QoS does not match is logged as such, naming the parameter).

Rate limit: the subscription keeps only the latest cloud; a thread of its own takes at most one every
`point_cloud_period` s of wall clock and processes it (parsing, range, self filter, voxels, the scene's apply)
off the executor. A refused cloud (fields, size, frame, no state) is logged with its reason, counted, and
changes nothing. `report` / `counters` describe the last cloud.
"""
from __future__ import annotations

import bisect
import threading
import time
from collections import deque

import numpy as np
import pinocchio as pin
from aerial_cap_interfaces.msg import ErrorCode
from nav_msgs.msg import Odometry
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState, PointCloud2, PointField

from aerial_cap_planner.core.scene.live_scene import Operation, SceneObject
from aerial_cap_planner.core.scene.point_cloud import REFUSE_FACTOR, CloudConfig, CloudError, SelfFilter, \
    cloud_voxels
from aerial_cap_planner.ros import conversions as C
from aerial_cap_planner.ros.node_runtime import LATEST, declare_parameters
from aerial_cap_planner.ros.parameters import POINT_CLOUD

OBJECT_ID = "point_cloud"
HISTORY_S = 2.0                 # s of states kept for placing clouds at their stamps
_FLOATS = {PointField.FLOAT32: "f4", PointField.FLOAT64: "f8"}


class CloudRefused(ValueError):
    """A cloud that cannot be used; `code` its ErrorCode value."""

    def __init__(self, reason: str, code: int = ErrorCode.INVALID_CLOUD):
        super().__init__(reason)
        self.code = code


def cloud_points(msg: PointCloud2, max_points: int) -> np.ndarray:
    """The (n, 3) x, y, z of a PointCloud2 (float32 / float64 fields, any point_step / row_step, either byte order);
    CloudRefused for missing fields, short data, or more than REFUSE_FACTOR x max_points points (before parsing)."""
    n = int(msg.width) * int(msg.height)
    if n > REFUSE_FACTOR * max_points:
        raise CloudRefused(f"{n} points ({msg.width} x {msg.height}), more than {REFUSE_FACTOR} x "
                           f"point_cloud_max_points ({max_points}): refused")
    fields = {f.name: f for f in msg.fields}
    missing = [a for a in "xyz" if a not in fields]
    if missing:
        raise CloudRefused(f"no {'/'.join(missing)} field (fields: {', '.join(fields) or 'none'})")
    order = ">" if msg.is_bigendian else "<"
    formats = []
    for a in "xyz":
        if fields[a].datatype not in _FLOATS or fields[a].count not in (0, 1):
            raise CloudRefused(f"field {a}: datatype {fields[a].datatype} count {fields[a].count}, expected one "
                               f"FLOAT32 or FLOAT64")
        formats.append(order + _FLOATS[fields[a].datatype])
    step, row = int(msg.point_step), int(msg.row_step)
    dtype = np.dtype({"names": list("xyz"), "formats": formats, "offsets": [fields[a].offset for a in "xyz"],
                      "itemsize": step})
    data = np.frombuffer(memoryview(msg.data), dtype=np.uint8)
    if n == 0:
        return np.zeros((0, 3))
    if step < dtype.itemsize or row < step * msg.width or len(data) < row * (msg.height - 1) + step * msg.width:
        raise CloudRefused(f"data of {len(data)} bytes too short for {msg.width} x {msg.height} points "
                           f"(point_step {step}, row_step {row})")
    if row == step * msg.width:
        cloud = np.frombuffer(data[:row * msg.height], dtype=dtype, count=n)
    else:                                     # padded rows
        cloud = np.concatenate([np.frombuffer(data[r * row: r * row + step * msg.width], dtype=dtype)
                                for r in range(msg.height)])
    return np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1).astype(float)


class PointCloudInput:
    """The node's cloud subscription, its state history and its processing thread (see the module docstring)."""

    def __init__(self, node, scene, robot):
        p = declare_parameters(node, POINT_CLOUD)
        self.topic = p["point_cloud_topic"]
        self.config = CloudConfig(resolution=p["point_cloud_resolution"], max_range=p["point_cloud_max_range"],
                                  padding=p["point_cloud_padding"], max_points=p["point_cloud_max_points"])
        self._period = p["point_cloud_period"]
        self._tolerance = p["point_cloud_state_tolerance"]
        self._node, self._scene, self._robot = node, scene, robot
        self.counters = dict(received=0, applied=0, refused=0, dropped=0, incompatible_publishers=0)
        self.report = None
        self.last_reason = ""
        self._lock = threading.Condition()
        self._pending = None
        self._closed = False
        self._times: deque = deque()
        self._states: deque = deque()
        self._joints = None
        self._thread = None
        if not self.topic:
            return
        self._filter = SelfFilter(robot)
        reliable = p["point_cloud_reliability"] == "reliable"
        qos = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE,
                         reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)

        def incompatible(status) -> None:
            self.counters["incompatible_publishers"] = status.total_count
            node.get_logger().error(
                f"point clouds on {node.resolve_topic_name(self.topic)}: a publisher's QoS does not match this "
                f"{p['point_cloud_reliability']} subscription (policy {status.last_policy_kind}, "
                f"{status.total_count} in all): no cloud of it arrives; a best-effort publisher needs "
                f"point_cloud_reliability:=best_effort")
        node.create_subscription(PointCloud2, self.topic, self._on_cloud, qos,
                                 event_callbacks=SubscriptionEventCallbacks(incompatible_qos=incompatible))
        node.create_subscription(Odometry, "odom", self._on_odom, LATEST)
        node.create_subscription(JointState, "joint_states", self._on_joints, LATEST)
        self._thread = threading.Thread(target=self._loop, name="point-cloud", daemon=True)
        self._thread.start()
        node.get_logger().info(f"point clouds from {node.resolve_topic_name(self.topic)}: {self.config}, at most "
                               f"one every {self._period:g} s")

    # ------------------------------------------------------------------------------------ inputs
    def _on_joints(self, msg: JointState) -> None:
        self._joints = msg

    def _on_odom(self, msg: Odometry) -> None:
        if self._joints is None:
            return
        try:
            q, _ = C.state_from_msgs(msg, self._joints, self._robot.arm_joint_names)
        except ValueError:
            return
        t = C.seconds(msg.header.stamp)
        with self._lock:
            if self._times and t <= self._times[-1]:
                if t < self._times[-1] - 1.0:          # the clock went back (a reset): a new history
                    self._times.clear()
                    self._states.clear()
                else:
                    return
            self._times.append(t)
            self._states.append(q)
            while self._times and self._times[0] < t - HISTORY_S:
                self._times.popleft()
                self._states.popleft()

    def _on_cloud(self, msg: PointCloud2) -> None:
        with self._lock:
            self.counters["received"] += 1
            if self._pending is not None:
                self.counters["dropped"] += 1
            self._pending = msg
            self._lock.notify()

    def state_at(self, t: float) -> np.ndarray:
        """The recorded configuration nearest stamp t; CloudRefused when none is within the tolerance."""
        with self._lock:
            times, states = list(self._times), list(self._states)
        if not times:
            raise CloudRefused("no state recorded yet (odom + joint_states)", ErrorCode.NO_STATE)
        k = bisect.bisect_left(times, t)
        best = min((i for i in (k - 1, k) if 0 <= i < len(times)), key=lambda i: abs(times[i] - t))
        if abs(times[best] - t) > self._tolerance:
            raise CloudRefused(f"no state within {self._tolerance:g} s of the cloud's stamp {t:.3f} s (recorded "
                               f"{times[0]:.3f} .. {times[-1]:.3f} s)", ErrorCode.NO_STATE)
        return states[best]

    # ------------------------------------------------------------------------------------ processing
    def _loop(self) -> None:
        next_slot = 0.0
        while True:
            with self._lock:
                while self._pending is None and not self._closed:
                    self._lock.wait()
                if self._closed:
                    return
            wait = next_slot - time.monotonic()
            if wait > 0:
                time.sleep(wait)                  # the rate limit: the latest cloud waits for its slot
            with self._lock:
                msg, self._pending = self._pending, None
            if msg is None:
                continue
            next_slot = time.monotonic() + self._period
            try:
                self.take(msg)
            except Exception as exc:  # noqa: BLE001 - the node keeps running whatever the cloud
                if not self._closed:
                    self._node.get_logger().error(f"point cloud: {exc!r}")

    def take(self, msg: PointCloud2) -> tuple[int, str]:
        """Process one cloud into the scene now: (ErrorCode value, message); refusals logged and counted."""
        try:
            code, message = self._take(msg)
        except (CloudRefused, CloudError) as exc:
            code, message = getattr(exc, "code", ErrorCode.INVALID_CLOUD), f"cloud refused: {exc}"
        if code != ErrorCode.SUCCESS:
            self.counters["refused"] += 1
            self.last_reason = message
            self._node.get_logger().warning(f"point cloud {C.error_name(code)}: {message}",
                                            throttle_duration_sec=2.0)
        else:
            self.counters["applied"] += 1
        return code, message

    def _take(self, msg: PointCloud2) -> tuple[int, str]:
        began = time.perf_counter()
        frame = msg.header.frame_id
        if frame not in ("", C.WORLD_FRAME, C.BASE_FRAME):
            raise CloudRefused(f"frame {frame!r} unknown (expected {C.WORLD_FRAME!r} or {C.BASE_FRAME!r})",
                               ErrorCode.UNKNOWN_FRAME)
        points = cloud_points(msg, self.config.max_points)
        q = self.state_at(C.seconds(msg.header.stamp))
        origin = q[:3].copy()
        if frame == C.BASE_FRAME:
            x, y, z, w = (float(c) for c in q[3:7])
            rotation = pin.Quaternion(w, x, y, z).normalized().matrix()
            points = points @ rotation.T + origin
        voxels, report = cloud_voxels(points, origin, q, self.config, self._filter)
        self.report = report
        present = any(e.id == OBJECT_ID for e in self._scene.snapshot.entries)
        if len(voxels) == 0:
            if not present:
                return ErrorCode.SUCCESS, f"{report}: nothing to add"
            change = SceneObject(OBJECT_ID, Operation.REMOVE)
        else:
            change = SceneObject(OBJECT_ID, voxels=voxels)
        code, message, version = self._scene.apply_objects([change], robot_check=False)
        if code == ErrorCode.SUCCESS:
            message = f"{report} -> scene version {version} in {time.perf_counter() - began:.3f} s"
        return code, message

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._lock.notify()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
