"""The execution monitor (ros/execution_monitor.py, no node): a scene change is checked against the motion still
ahead on the node's clock; a controller that started the plan late (its planned origin past on receipt) is
followed by shifting the watch, or a box on the robot's way would be taken for one behind it."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("rclpy")          # ros/__init__ imports the ROS message packages

from aerial_cap_planner.core.scene.live_scene import LiveScene, Pose, Primitive, SceneObject  # noqa: E402
from aerial_cap_planner.core.scene.scenario import load_scenario  # noqa: E402
from aerial_cap_planner.ros.execution_monitor import ExecutionMonitor  # noqa: E402


class Scene:
    """What the monitor needs of the SceneServer: the snapshot and the listeners of its changes."""

    def __init__(self, scenario):
        self.live = LiveScene(scenario)
        self.listeners = []

    @property
    def snapshot(self):
        return self.live.snapshot

    def add_listener(self, fn):
        self.listeners.append(fn)

    def apply(self, objects):
        snapshot = self.live.apply(objects)
        for fn in self.listeners:
            fn(snapshot)


@pytest.mark.parametrize("late", [0.0, 1.7])
def test_a_box_on_the_way_is_found_on_the_clock_the_controller_runs(late):
    scenario = load_scenario("pipe")
    robot = scenario.robot
    t = np.arange(0.0, 3.0, 0.001)
    # the vehicle 1 m above the pipe's top moving along x at 0.5 m/s (clear of everything)
    q = np.array([robot.configuration([-1.0 + 0.5 * s, 0.0, 2.6], [0.0, 0.0, 0.0]) for s in t])
    clock = {"now": 1.5}
    scene = Scene(scenario)
    logger = SimpleNamespace(warning=lambda text: None)
    monitor = ExecutionMonitor(scene, robot, scenario.clearance, lambda: clock["now"], logger)
    with monitor.watching(SimpleNamespace(t=t, q=q), 0.0, scene.snapshot.version) as watch:
        if late:
            watch.shift(late)          # the controller runs the motion `late` s behind the plan's clock
        # a box where the vehicle starts: 0.75 m behind it on the plan's clock (now 1.5 s), ahead on the late
        # controller's (the vehicle leaves it at 1.7 s)
        centre = tuple(float(v) for v in q[0, :3])
        scene.apply([SceneObject("box", primitives=(Primitive("box", (0.1, 0.1, 0.1)),), pose=Pose(centre))])
        assert watch.invalid.is_set() == bool(late), watch.reason
        if late:
            assert "box" in watch.reason and "0.20 s ahead" in watch.reason, watch.reason
