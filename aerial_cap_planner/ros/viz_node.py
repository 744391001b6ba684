"""viz_node: the run live in Foxglove. Reads the nodes' topics and serves them on a local Foxglove WebSocket
(foxglove-sdk); optionally records what it reads into a rosbag2 MCAP bag (`record`).

Node `viz`. Subscribes
    odom, joint_states           the state: the robot's links placed by forward kinematics (core/model/links.py)
    end_effector_pose            the executed tip path
    scene_markers                the obstacles (latched)
    robot_description            the URDF (latched), passed on for Foxglove's URDF layer
    planned_trajectory           the reference of the latest plan (latched); reference_trajectory too (a reference
                                 sent straight to the controller)
    predicted_path               the planner's predicted tip (latched)
    planning_tree                the search tree (latched)
Foxglove channels (ws://host:port, subprotocol foxglove.sdk.v1; conversions/foxglove.py)
    /tf                foxglove.FrameTransforms: world -> base_link, arm links, end_effector      every period
    /executed_path     foxglove.SceneUpdate: the tip path since the latest plan                    every period
    /scene             foxglove.SceneUpdate: obstacles                              on change and on subscribe
    /robot             foxglove.SceneUpdate: collision shapes and rotors in the link frames       "
    /reference_path    foxglove.SceneUpdate: the reference's tip positions                         "
    /predicted_path    foxglove.SceneUpdate: the predicted tip                                      "
    /planning_tree     foxglove.SceneUpdate: tree edges, vertices, solution, goal                  "
    /robot_description JSON {"data": URDF}                                                          "
The period is 1 / `rate` (20 Hz) of wall clock; the "latched" channels are sent again at the next period after a
client subscribes, so a viewer that connects late still gets them. With `record: PATH` the node also reads the
actuator commands, the statuses, the tracking error and the predicted vehicle path, and writes every message it
receives to the bag at PATH (a new directory; ros/bag.py), closed when the node stops.
"""
from __future__ import annotations

import json
import threading

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path as PathMsg
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from aerial_cap_planner.core.model.links import link_placements
from aerial_cap_planner.ros import conversions as C
from aerial_cap_planner.ros.conversions import foxglove as F
from aerial_cap_planner.ros.node_runtime import (
    COMMAND,
    LATCHED,
    STREAM,
    NodeConfigError,
    declare_parameters,
    declare_scenario,
    load_scenario_parameters,
    run,
)
from aerial_cap_planner.ros.parameters import VIZ

# Streams: best effort (any publisher matches) with a deep queue, so that a recording loses nothing while the node
# is busy sending to Foxglove.
STREAMS_IN = QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT)
LATCHED_CHANNELS = ("/scene", "/robot", "/reference_path", "/predicted_path", "/planning_tree", "/robot_description")


class _Listener:
    """foxglove-sdk server callbacks (its own thread): a subscription makes the latched channels go out again."""

    def __init__(self):
        self.resend = threading.Event()

    def on_subscribe(self, client, channel) -> None:
        self.resend.set()

    def on_unsubscribe(self, client, channel) -> None:
        pass


class VizNode(Node):
    """The nodes' topics as Foxglove channels on a local WebSocket server (module docstring)."""

    NODE_NAME = "viz"

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        declare_scenario(self)
        p = declare_parameters(self, VIZ)
        self._scenario = load_scenario_parameters(self)
        self._robot = self._scenario.robot
        self._data = self._robot.create_data()
        self._joint_names = self._robot.arm_joint_names
        self._max_points = p["executed_path_points"]
        self._lock = threading.Lock()
        self._odom = self._joints = None
        self._tip_latest = None
        self._executed: list = []
        self._latched: dict = {}            # channel topic -> SceneUpdate or dict, to send (again)
        self._dirty: set = set()
        self._state_sent = None
        self._bag = None
        self._server = None
        if p["record"]:
            from aerial_cap_planner.ros.bag import BagError, BagWriter
            try:
                self._bag = BagWriter(p["record"])
            except BagError as exc:
                raise NodeConfigError(f"parameter record: {exc}") from None
            self._bag.custom_data["aerial_cap_planner.scenario"] = self._scenario.name
        self._start_server(p["host"], p["port"])
        self._subscribe()
        self._set_latched("/robot", F.SceneUpdate(entities=F.robot_entities(
            self._robot, F.timestamp(0.0))))
        self.create_timer(1.0 / p["rate"], self._tick)
        self.get_logger().info(
            f"Foxglove WebSocket on ws://{p['host']}:{self._server.port} (open it in Foxglove: Open connection -> "
            f"Foxglove WebSocket); {len(self._channels)} channels at {p['rate']:g} Hz"
            + (f"; recording to {p['record']}" if self._bag is not None else ""))

    # ---------------------------------------------------------------------------- set-up
    def _start_server(self, host: str, port: int) -> None:
        import foxglove
        from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
        self._listener = _Listener()
        try:
            self._server = foxglove.start_server(name="aerial_cap_planner", host=host, port=port,
                                                 server_listener=self._listener)
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types (address in use, ...)
            raise NodeConfigError(f"cannot serve Foxglove on {host}:{port}: {exc}") from None
        self._channels = {"/tf": FrameTransformsChannel("/tf")}
        for topic in ("/executed_path",) + LATCHED_CHANNELS[:-1]:
            self._channels[topic] = SceneUpdateChannel(topic)
        # The ROS type's name, JSON-encoded: what Foxglove's URDF layer takes from a topic.
        schema = json.dumps({"type": "object", "properties": {"data": {"type": "string"}}}).encode()
        self._channels["/robot_description"] = foxglove.Channel(
            "/robot_description", message_encoding="json",
            schema=foxglove.Schema(name="std_msgs/msg/String", encoding="jsonschema", data=schema))

    def _subscribe(self) -> None:
        from aerial_cap_planner.ros.bag import recording_callback

        def sub(msg_type, topic, callback, qos, offered=STREAM):
            if self._bag is not None:
                self._bag.add_topic(topic, msg_type, offered)
            callback, raw = recording_callback(self._bag, topic, msg_type, callback)
            self.create_subscription(msg_type, topic, callback, qos, raw=raw)
        sub(Odometry, "odom", self._on_odom, STREAMS_IN)
        sub(JointState, "joint_states", self._on_joints, STREAMS_IN)
        sub(PoseStamped, "end_effector_pose", self._on_tip, STREAMS_IN)
        sub(MarkerArray, "scene_markers", self._on_scene, LATCHED, LATCHED)
        sub(String, "robot_description", self._on_description, LATCHED, LATCHED)
        sub(MultiDOFJointTrajectory, "planned_trajectory", self._on_plan, LATCHED, LATCHED)
        sub(MultiDOFJointTrajectory, "reference_trajectory", self._on_reference, COMMAND, COMMAND)
        sub(PathMsg, "predicted_path", self._on_predicted, LATCHED, LATCHED)
        sub(MarkerArray, "planning_tree", self._on_tree, LATCHED, LATCHED)
        if self._bag is not None:
            # Recorded, not shown: what else a run is judged by.
            sub(PathMsg, "predicted_base_path", None, LATCHED, LATCHED)
            sub(Float64MultiArray, "actuator_commands", None, STREAMS_IN)
            sub(JointState, "actuator_commands_stamped", None, STREAMS_IN)
            sub(Vector3Stamped, "tracking_error", None, STREAMS_IN)
            sub(DiagnosticStatus, "simulator_status", None, QoSProfile(depth=50))
            for topic in ("controller_status", "planner_status"):
                sub(DiagnosticStatus, topic, None, QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                                                              durability=LATCHED.durability), LATCHED)

    # ---------------------------------------------------------------------------- callbacks
    def _set_latched(self, topic: str, message) -> None:
        with self._lock:
            self._latched[topic] = message
            self._dirty.add(topic)

    def _on_odom(self, msg):
        self._odom = msg

    def _on_joints(self, msg):
        self._joints = msg

    def _on_tip(self, msg):
        p = msg.pose.position
        self._tip_latest = (p.x, p.y, p.z)

    def _on_scene(self, msg):
        self._set_latched("/scene", F.markers_update(msg))

    def _on_description(self, msg):
        self._set_latched("/robot_description", {"data": msg.data})

    def _on_plan(self, msg):
        self._reference(msg)
        with self._lock:
            self._executed = []             # a new plan: its execution starts a new path

    def _on_reference(self, msg):
        self._reference(msg)

    def _reference(self, msg):
        points = C.trajectory_tip_positions(msg)
        ts = F.timestamp_of(msg.header.stamp)
        self._set_latched("/reference_path", F.SceneUpdate(
            entities=[F.path_entity("reference", points, ts, thickness=0.012)]))

    def _on_predicted(self, msg):
        _, points, _ = C.path_arrays(msg)
        ts = F.timestamp_of(msg.header.stamp)
        self._set_latched("/predicted_path", F.SceneUpdate(
            entities=[F.path_entity("predicted", points, ts, thickness=0.008)]))

    def _on_tree(self, msg):
        self._set_latched("/planning_tree", F.markers_update(msg))

    # ---------------------------------------------------------------------------- the period
    def _tick(self) -> None:
        """Frame transforms and the executed path; the latched channels when changed or newly subscribed."""
        odom, joints = self._odom, self._joints
        t = None
        if odom is not None and joints is not None:
            try:
                q, _ = C.state_from_msgs(odom, joints, self._joint_names)
            except ValueError as exc:
                self.get_logger().warning(f"state not shown: {exc}", throttle_duration_sec=10.0)
            else:
                t = C.seconds(odom.header.stamp)
                self._channels["/tf"].log(F.frame_transforms(link_placements(self._robot, self._data, q), t))
        tip = self._tip_latest
        with self._lock:
            if tip is not None and (not self._executed or self._executed[-1] != tip):
                self._executed.append(tip)
                del self._executed[:-self._max_points]
            executed = np.array(self._executed, dtype=float).reshape(-1, 3)
        if executed.shape[0]:
            self._channels["/executed_path"].log(F.SceneUpdate(entities=[F.path_entity(
                "executed", executed, F.timestamp(t or 0.0), thickness=0.01)]))
        if self._listener.resend.is_set():
            self._listener.resend.clear()
            with self._lock:
                self._dirty.update(self._latched)
        with self._lock:
            due = [(topic, self._latched[topic]) for topic in self._dirty]
            self._dirty.clear()
        for topic, message in due:
            self._channels[topic].log(message)       # a dict goes out as JSON

    def close(self) -> None:
        if self._server is not None:
            self._server.stop()
        if self._bag is not None:
            path = self._bag.close()
            self.get_logger().info(f"bag written: {path} ({sum(self._bag.counts().values())} messages)")


def main(args=None):
    raise SystemExit(run(VizNode, args))


if __name__ == "__main__":
    main()
