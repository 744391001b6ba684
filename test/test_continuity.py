"""A reference that starts where the robot is held is continuous with the hold for every yaw branch
(core/control/continuity.py).

storage_tank holds its follow yaw on the branch -4.84 rad; the plan sent to controller_node carries it as a
quaternion, read back in (-pi, pi] (1.44 rad). Compared without the wrap the two were 2 pi apart, so the
controller was reset at the start of the plan and the contact push its integral held went with it (bench-physics:
the normal force zero at the plan's start, 97.9 % positive on storage_tank, 75.8 % on inside_corner).
"""
from __future__ import annotations

import numpy as np
import pytest

from aerial_cap_planner.core.control.continuity import task_gap
from aerial_cap_planner.core.control.tasks import Task
from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop


def test_angular_components_are_compared_modulo_two_pi():
    task = Task.of("tip_position", "tip_pointing", "base_yaw")
    a = np.array([0.1, 0.2, 0.3, 1.0, 0.0, 0.0, -4.8419])
    b = a.copy()
    b[6] += 2.0 * np.pi
    assert task_gap(task, a, b) < 1e-12
    b[6] += 0.01
    assert task_gap(task, a, b) == pytest.approx(0.01)
    b = a.copy()
    b[0] += 2.0 * np.pi        # a position is not an angle
    assert task_gap(task, a, b) == pytest.approx(2.0 * np.pi)


@pytest.mark.parametrize("name", ["storage_tank", "inside_corner"])
def test_the_hold_sent_as_a_message_is_continuous_with_itself(name):
    pytest.importorskip("trajectory_msgs")
    from aerial_cap_planner.ros.conversions.plans import reference_to_msg
    from aerial_cap_planner.ros.conversions.reference import reference_from_msg
    scenario = load_scenario(name)
    loop = ClosedLoop.build(scenario)
    start = loop.start_state()
    robot = loop.controller.robot
    tip = robot.end_effector(robot.create_data(), start.q).position
    x = loop.search_point(tip, start.q)
    held = loop.task_space.hold(np.arange(3) * 0.01, x)
    task = loop.task_space.controller_task()
    parsed = reference_from_msg(reference_to_msg(held, task), task).reference
    gap = task_gap(task, held.y[0], parsed.y[0])
    assert gap < 1e-6, gap
    if name == "storage_tank":      # the branch differs from the message's (-pi, pi]
        assert float(np.max(np.abs(held.y[0] - parsed.y[0]))) > 6.0
