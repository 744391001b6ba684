"""Seeing and keeping a run: viz_node's Foxglove WebSocket during a demo (every advertised channel receives data,
the transforms at >= 10 Hz), and the rosbag2 MCAP bags of the same run (`aerial-cap demo --record` and viz_node's
`record` parameter) read back by an independent reader (rosbags), and replayed (`aerial-cap replay`) into the
demo's very tracking arrays.

One demo run (a nearby goal) serves every test of the module.
"""
from __future__ import annotations

import asyncio
import json
import socket
import subprocess
import threading
import time
from collections import defaultdict

import numpy as np
import pytest

pytest.importorskip("rclpy")

from ros_helpers import BIN, REPO, Processes, ros_env  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

NEAR_GOAL = ["-0.7", "0.0", "1.615"]
# What the demo's client records (DemoClient with record=...): topic -> type.
DEMO_TOPICS = {
    "/end_effector_pose": "geometry_msgs/msg/PoseStamped", "/odom": "nav_msgs/msg/Odometry",
    "/joint_states": "sensor_msgs/msg/JointState", "/actuator_commands_stamped": "sensor_msgs/msg/JointState",
    "/actuator_commands": "std_msgs/msg/Float64MultiArray", "/tracking_error": "geometry_msgs/msg/Vector3Stamped",
    "/controller_status": "diagnostic_msgs/msg/DiagnosticStatus",
    "/simulator_status": "diagnostic_msgs/msg/DiagnosticStatus",
    "/planner_status": "diagnostic_msgs/msg/DiagnosticStatus",
    "/planned_trajectory": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "/reference_trajectory": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "/predicted_path": "nav_msgs/msg/Path", "/predicted_base_path": "nav_msgs/msg/Path",
    "/planning_tree": "visualization_msgs/msg/MarkerArray", "/scene_markers": "visualization_msgs/msg/MarkerArray",
    "/robot_description": "std_msgs/msg/String",
}
CHANNELS = {"/tf", "/executed_path", "/scene", "/robot", "/reference_path", "/predicted_path", "/planning_tree",
            "/robot_description"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FoxgloveClient:
    """A Foxglove WebSocket client (subprotocol foxglove.sdk.v1) in a thread: subscribes to every channel the
    server advertises and keeps (arrival time, payload size) of each message per topic."""

    def __init__(self, port: int):
        self.port = port
        self.advertised: dict[int, dict] = {}
        self.messages = defaultdict(list)
        self.server_info = None
        self.error = None
        self.connected = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self._thread.start()

    async def _run(self):
        import websockets
        try:
            deadline = time.monotonic() + 120
            while True:
                try:
                    ws = await websockets.connect(f"ws://127.0.0.1:{self.port}", subprotocols=["foxglove.sdk.v1"],
                                                  max_size=None)
                    break
                except OSError:
                    if time.monotonic() > deadline or self._stop.is_set():
                        raise
                    await asyncio.sleep(0.2)
            self.connected.set()
            subscriptions = {}
            async with ws:
                while not self._stop.is_set():
                    try:
                        data = await asyncio.wait_for(ws.recv(), 0.2)
                    except asyncio.TimeoutError:
                        continue
                    if isinstance(data, str):
                        message = json.loads(data)
                        if message["op"] == "serverInfo":
                            self.server_info = message
                        elif message["op"] == "advertise":
                            new = []
                            for channel in message["channels"]:
                                self.advertised[channel["id"]] = channel
                                subscriptions[len(subscriptions) + 1] = channel["topic"]
                                new.append({"id": len(subscriptions), "channelId": channel["id"]})
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                    elif data[0] == 1:                  # messageData: op, subscription id, log time, payload
                        subscription = int.from_bytes(data[1:5], "little")
                        self.messages[subscriptions[subscription]].append((time.monotonic(), len(data) - 13))
        except Exception as exc:  # noqa: BLE001 - reported by the test
            self.error = exc

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=10)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """viz_node (recording too) beside `aerial-cap demo --record`, a Foxglove client connected throughout."""
    out = tmp_path_factory.mktemp("viz_demo")
    port = free_port()
    processes = Processes(out)
    viz = processes.start("viz_node", {"port": port, "record": str(out / "viz_bag")})
    client = FoxgloveClient(port)
    try:
        assert client.connected.wait(120), f"no Foxglove server on port {port}: {client.error}\n{processes.logs()}"
        began = time.monotonic()
        demo = subprocess.run([str(BIN / "aerial-cap"), "demo", "--scenario", "pipe", "--goal", *NEAR_GOAL,
                               "--out", str(out), "--record", str(out / "demo_bag")], env=ros_env(), cwd=str(REPO),
                              capture_output=True, text=True, timeout=300)
        ended = time.monotonic()
    finally:
        client.stop()
        viz_status = viz.stop()
    output = demo.stdout + demo.stderr
    assert demo.returncode == 0, output
    assert viz_status == 0, viz.log()
    return {"out": out, "client": client, "window": (began, ended), "output": output, "viz_log": viz.log()}


def test_every_advertised_channel_receives_data(run):
    client = run["client"]
    assert client.error is None, client.error
    topics = {channel["topic"] for channel in client.advertised.values()}
    assert topics == CHANNELS, topics
    silent = [t for t in topics if not client.messages[t]]
    assert not silent, (silent, run["viz_log"])
    for topic in ("/scene", "/robot", "/reference_path", "/predicted_path", "/planning_tree"):
        assert max(size for _, size in client.messages[topic]) > 100, topic
    # The streams at >= 10 Hz over the demo (the node's period is 20 Hz of wall clock).
    began, ended = run["window"]
    for topic in ("/tf", "/executed_path"):
        times = np.array([t for t, _ in client.messages[topic] if began <= t <= ended])
        rate = (times.size - 1) / (times[-1] - times[0])
        print(f"\n{topic}: {rate:.1f} Hz over {times[-1] - times[0]:.1f} s, largest gap {np.diff(times).max():.3f} s")
        assert rate >= 10.0, (topic, rate)


def _rosbags_read(path):
    """topic -> (type, count, deserialized messages) with rosbags, its types parsed from the bag's own
    definitions (an empty type store: every definition the bag stores must be complete)."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    store = get_typestore(Stores.EMPTY)
    out = {}
    with Reader(path) as reader:
        for connection in reader.connections:
            store.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
            out[connection.topic] = [connection.msgtype, connection.msgcount, []]
        for connection, _, raw in reader.messages():
            out[connection.topic][2].append(store.deserialize_cdr(raw, connection.msgtype))
    return out


def test_demo_bag_read_back_by_rosbags(run):
    from aerial_cap_planner.ros.bag import read_bag
    bag = run["out"] / "demo_bag"
    read = _rosbags_read(bag)
    assert {topic: entry[0] for topic, entry in read.items()} == DEMO_TOPICS
    # Counts as recorded: metadata.yaml's, the messages rosbags finds, and those this package reads back.
    ours = defaultdict(list)
    for item in read_bag(bag):
        ours[item.topic].append(item.message)
    for topic, (_, count, messages) in read.items():
        assert count == len(messages) == len(ours[topic]), topic
    for topic in ("/end_effector_pose", "/odom", "/joint_states", "/actuator_commands_stamped"):
        assert len(ours[topic]) > 200, topic
    # Same content through both readers (the last pose, the executed reference's stamp, a status's values).
    p, q = read["/end_effector_pose"][2][-1].pose.position, ours["/end_effector_pose"][-1].pose.position
    assert (p.x, p.y, p.z) == (q.x, q.y, q.z)
    a, b = read["/reference_trajectory"][2][0], ours["/reference_trajectory"][0]
    assert (a.header.stamp.sec, a.header.stamp.nanosec) == (b.header.stamp.sec, b.header.stamp.nanosec)
    assert len(a.points) == len(b.points) > 10
    assert [kv.key for kv in read["/controller_status"][2][-1].values] == [
        kv.key for kv in ours["/controller_status"][-1].values]


def test_viz_node_bag_read_back_by_rosbags(run):
    read = _rosbags_read(run["out"] / "viz_bag")
    for topic in ("/odom", "/joint_states", "/end_effector_pose", "/actuator_commands_stamped",
                  "/controller_status", "/planning_tree", "/predicted_path", "/scene_markers"):
        assert read[topic][1] == len(read[topic][2]) > 0, topic
    assert read["/odom"][0] == "nav_msgs/msg/Odometry"


def test_replay_redraws_the_live_tracking_figure(run, tmp_path):
    from aerial_cap_planner.ros.tracking import TrackingSeries
    result = subprocess.run([str(BIN / "aerial-cap"), "replay", str(run["out"] / "demo_bag"), "--out", str(tmp_path)],
                            cwd=str(REPO), capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    live = TrackingSeries.load(run["out"] / "demo_pipe_tracking.npz")
    replayed = TrackingSeries.load(tmp_path / "pipe_tracking.npz")
    assert live.t.size > 100
    for name in TrackingSeries.FIELDS:
        assert np.array_equal(getattr(live, name), getattr(replayed, name)), name
    assert (tmp_path / "pipe_tracking.png").stat().st_size > 10_000
    assert (tmp_path / "pipe_plan.png").stat().st_size > 10_000
