"""The live planning scene in the nodes: owned by the planner node (`SceneServer`), mirrored by the simulator and
the controller (`SceneMirror`).

SceneServer (on the planner node; core/scene/live_scene.py holds the scene and its rules)
    apply_scene         aerial_cap_interfaces/srv/ApplyScene: a list of CollisionObject changes, all or none;
                        error_code SUCCESS or the first refusal's code, message naming object and field, version
    get_scene           aerial_cap_interfaces/srv/GetScene: the current Scene
    collision_object    aerial_cap_interfaces/msg/CollisionObject, reliable, depth 100: one change, fire and
                        forget (a refused one is logged with its code and reason)
    scene               aerial_cap_interfaces/msg/Scene, reliable, transient local, depth 1: the scene after
                        every applied change (and version 0 at start-up)
    scene_markers       visualization_msgs/MarkerArray, transient local: the scene drawn (a DELETEALL first)
Seeded from the node's scenario (version 0: the YAML's obstacles); each applied call increments the version by one.
The robot check (no change may put the robot inside an object) uses the latest odom + joint_states the node holds
(none yet: no check). Applies are serialized by a lock; the snapshots handed out are immutable.

SceneMirror (simulator, controller): subscribes to `scene` (transient local: a node started later gets the current
one), keeps the version it holds and calls its owner with every new snapshot.
"""
from __future__ import annotations

import threading
import time

from aerial_cap_interfaces.msg import CollisionObject, ErrorCode, Scene
from aerial_cap_interfaces.srv import ApplyScene, GetScene
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray

from aerial_cap_planner.core.scene.live_scene import LiveScene, SceneError, SceneSnapshot, use_scene
from aerial_cap_planner.ros import conversions as C
from aerial_cap_planner.ros.conversions.live_scene import (
    live_scene_markers,
    scene_msg,
    scene_objects_from_msgs,
    snapshot_from_scene_msg,
)
from aerial_cap_planner.ros.node_runtime import LATCHED

# Fire-and-forget changes: reliable (none lost while the node keeps up), a burst of them queued.
UPDATES = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)


class SceneServer:
    """The scene a node owns: its services, topics and the snapshot planning reads.

    `state()` returns the latest (odom, joint_states) messages (None, None before any); `robot` the RobotModel
    (joint names). Listeners (`add_listener(fn)`) are called with every new snapshot, on the thread that applied it."""

    def __init__(self, node, scenario, robot, state):
        self._node = node
        self._scene = LiveScene(scenario)
        self._scenario_name = scenario.name
        self._robot = robot
        self._state = state
        self._lock = threading.Lock()
        self._listeners = []
        self._in_loop: dict[int, SceneSnapshot] = {}
        self._pub_scene = node.create_publisher(Scene, "scene", LATCHED)
        self._pub_markers = node.create_publisher(MarkerArray, "scene_markers", LATCHED)
        node.create_service(ApplyScene, "apply_scene", self._on_apply)
        node.create_service(GetScene, "get_scene", self._on_get)
        node.create_subscription(CollisionObject, "collision_object", self._on_object, UPDATES)
        self.last_apply_s = 0.0
        # The scene and its markers (large messages with many objects) are built and published by a thread of their
        # own, so that apply_scene answers first; it publishes the latest snapshot (versions in between may be
        # skipped: `scene` is a state, not a log of changes).
        self._pending: SceneSnapshot | None = self._scene.snapshot
        self._wake = threading.Condition()
        self._closed = False
        self._publisher = threading.Thread(target=self._publish_loop, name="scene-publisher", daemon=True)
        self._publisher.start()

    @property
    def snapshot(self) -> SceneSnapshot:
        return self._scene.snapshot

    def add_listener(self, fn) -> None:
        self._listeners.append(fn)

    # ------------------------------------------------------------------------------------ changes
    def apply(self, msgs) -> tuple[int, str, int]:
        """Apply CollisionObject messages all or none: (ErrorCode value, message, version after)."""
        try:
            objects = scene_objects_from_msgs(msgs)
        except SceneError as exc:
            return int(exc.code), str(exc), self._scene.version
        return self.apply_objects(objects)

    def apply_objects(self, objects, robot_check: bool = True) -> tuple[int, str, int]:
        """Apply core SceneObjects all or none (robot_check: refuse a change that puts the robot, at the latest
        state, inside an object); (ErrorCode value, message, version after)."""
        began = time.perf_counter()
        with self._lock:
            try:
                snapshot = self._scene.apply(objects, self._robot_q() if robot_check else None)
            except SceneError as exc:
                return int(exc.code), str(exc), self._scene.version
            self.last_apply_s = time.perf_counter() - began
            for fn in self._listeners:          # in the order of the versions (execution monitoring first)
                fn(snapshot)
        with self._wake:
            self._pending = snapshot
            self._wake.notify()
        ids = ", ".join(dict.fromkeys(o.id for o in objects))
        return (ErrorCode.SUCCESS, f"applied {len(objects)} change(s) ({ids[:200]}): scene version "
                f"{snapshot.version}", snapshot.version)

    def _robot_q(self):
        odom, joints = self._state()
        if odom is None or joints is None:
            return None
        try:
            return C.state_from_msgs(odom, joints, self._robot.arm_joint_names)[0]
        except ValueError:
            return None

    def _publish_loop(self) -> None:
        while True:
            with self._wake:
                while self._pending is None and not self._closed:
                    self._wake.wait()
                if self._closed:
                    return
                snapshot, self._pending = self._pending, None
            try:
                stamp = self._node.get_clock().now().nanoseconds * 1e-9
                self._pub_scene.publish(scene_msg(snapshot, self._scenario_name, stamp))
                self._pub_markers.publish(live_scene_markers(snapshot))
            except Exception as exc:  # noqa: BLE001 - the context may be shutting down
                if not self._closed:
                    self._node.get_logger().error(f"publishing the scene failed: {exc!r}")

    def close(self) -> None:
        with self._wake:
            self._closed = True
            self._wake.notify()
        self._publisher.join(timeout=5.0)

    def _on_apply(self, request, response):
        code, message, version = self.apply(list(request.objects))
        response.error_code.val = code
        response.message = message
        response.version = version
        # rclpy refuses one call site logging at two severities: one site each
        if code == ErrorCode.SUCCESS:
            self._node.get_logger().info(f"apply_scene: {message}")
        else:
            self._node.get_logger().warning(f"apply_scene refused: {C.error_name(code)}: {message}")
        return response

    def _on_get(self, request, response):
        stamp = self._node.get_clock().now().nanoseconds * 1e-9
        response.scene = scene_msg(self.snapshot, self._scenario_name, stamp)
        return response

    def _on_object(self, msg) -> None:
        code, message, _ = self.apply([msg])
        if code != ErrorCode.SUCCESS:
            self._node.get_logger().warning(f"collision_object refused: {C.error_name(code)}: {message}")

    # ------------------------------------------------------------------------------------ planning
    def use_in(self, loop) -> SceneSnapshot:
        """Put the current scene in `loop` (a core ClosedLoop of the owner: goal checks, rest states) unless it
        holds it already; the snapshot the loop now holds (to be planned in: `in_loop(loop)`)."""
        snapshot = self.snapshot
        held = self._in_loop.get(id(loop))
        if held is None or held.version != snapshot.version:
            if held is not None or snapshot.version != 0:
                use_scene(loop, snapshot)
            self._in_loop[id(loop)] = snapshot
        return self._in_loop[id(loop)]

    def held(self, loop) -> SceneSnapshot:
        """The snapshot `use_in` last put in `loop`."""
        return self._in_loop.get(id(loop), self.snapshot)


class SceneMirror:
    """A node's copy of the scene published on `scene`: `version` (-1 before any), `snapshot`. Each new one is put
    in `loop` (a core ClosedLoop: its collision checker), redrawn on `markers` (a scene_markers publisher) and given
    to `on_scene(snapshot)`, on the node's executor. An unusable message is logged and ignored."""

    def __init__(self, node, loop=None, markers=None, on_scene=None):
        self._node = node
        self._loop = loop
        self._markers = markers
        self._on_scene = on_scene
        self.snapshot: SceneSnapshot | None = None
        self.scenario = ""
        node.create_subscription(Scene, "scene", self._on_msg, LATCHED)

    @property
    def version(self) -> int:
        return -1 if self.snapshot is None else self.snapshot.version

    def _on_msg(self, msg: Scene) -> None:
        try:
            snapshot = snapshot_from_scene_msg(msg)
        except SceneError as exc:
            self._node.get_logger().error(f"scene version {msg.version} ignored: {exc}")
            return
        if self._loop is not None and (self.snapshot is not None or snapshot.version != 0):
            use_scene(self._loop, snapshot)
        self.snapshot, self.scenario = snapshot, msg.scenario
        if self._markers is not None:
            self._markers.publish(live_scene_markers(snapshot))
        if snapshot.version:
            self._node.get_logger().info(f"scene version {snapshot.version} ({len(snapshot.entries)} objects)")
        if self._on_scene is not None:
            self._on_scene(snapshot)
