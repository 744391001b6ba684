"""Replanning while the robot brakes (core/replanning/braked_root.py): the closed loop predicted from a measured
state through the braking of a canceled plan agrees with the closed loop that ran it; a plan from that predicted
root is valid and continues the braked reference in position, velocity and acceleration."""
import numpy as np
import pytest

from aerial_cap_planner.core.control.controllers import ControllerState
from aerial_cap_planner.core.control.tasks import TaskReference
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.replanning import braked_root, prediction_loop, start_deviation
from aerial_cap_planner.core.replanning.braked_root import braked_reference
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.simulation.simulator import ClosedLoopState

BUDGET = PlannerConfig(seed=3, time_limit=300.0, max_iterations=1500)


@pytest.fixture(scope="module")
def canceled(scenarios, start_states):
    """pipe's plan canceled where its tip is fastest (in the middle 60 % of the motion); the loops that planned it
    and that brake it (not stopping at a violation: the short braking saturates rotors for a few tens of ms)."""
    planning = ClosedLoop.build(scenarios["pipe"])
    plan = ControlAwarePlanner(planning, BUDGET).solve(start_states["pipe"], scenarios["pipe"].goal)
    assert plan.success, plan.failure_reason
    dim = planning.task_space.controller_task().dim
    tr = plan.trajectory
    reference = TaskReference(tr.t, tr.y[:, :dim], tr.yd[:, :dim], tr.ydd[:, :dim])
    t = plan.motion.t
    middle = (t > t[0] + 0.2 * plan.stats.trajectory_time_s) & (t < t[0] + 0.8 * plan.stats.trajectory_time_s)
    speeds = np.linalg.norm(reference.interpolate(t)[1][:, :3], axis=1)
    k = int(np.argmax(np.where(middle, speeds, -1.0)))
    return prediction_loop(scenarios["pipe"]), planning, reference, float(t[k]), plan.motion.state_at(k)


def test_the_prediction_from_a_measured_state_matches_the_closed_loop_braking(canceled):
    loop, planning, reference, cancel, at_cancel = canceled
    speed = np.linalg.norm(reference.interpolate(cancel)[1][:3])
    assert speed > 0.3                                     # canceled while moving
    horizon = 1.0
    # What ran: the closed loop (its own controller state) from the cancel along the braked reference.
    truth = braked_root(loop, reference, cancel, at_cancel, cancel + horizon, loop.simulator.control_period)
    # What a node measures 20 ms into the braking: q and v only (the controller's state taken at them).
    k = int(np.searchsorted(truth.motion.t, cancel + 0.02))
    q, v = truth.motion.q[k], truth.motion.v[k]
    measured = ClosedLoopState(float(truth.motion.t[k]), q.copy(), v.copy(), ControllerState.at(q, v))
    predicted = braked_root(loop, reference, cancel, measured, cancel + horizon, loop.simulator.control_period)
    assert predicted.time == pytest.approx(truth.time) and truth.time == pytest.approx(cancel + horizon)
    assert predicted.motion.t[-1] == pytest.approx(predicted.time)
    deviation = start_deviation(predicted.state, truth.state.q)
    assert deviation["vehicle_m"] < 1e-3 and deviation["attitude_rad"] < 5e-3 and deviation["joints_rad"] < 5e-3
    # the braked reference rests from t_c + T_b on: the root has the task at rest
    _, yd, ydd = predicted.braking.interpolate(horizon)
    assert np.abs(yd).max() < 1e-12 and np.abs(ydd).max() < 1e-12
    assert predicted.braking.duration < horizon


def test_a_root_asked_inside_the_braking_is_moved_to_its_end(canceled):
    loop, planning, reference, cancel, at_cancel = canceled
    root = braked_root(loop, reference, cancel, at_cancel, cancel + 0.01, loop.simulator.control_period)
    assert root.time == pytest.approx(cancel + root.braking.duration, abs=loop.simulator.config.dt)


def test_a_plan_from_the_predicted_root_continues_the_braked_reference(canceled, scenarios):
    loop, planning, reference, cancel, at_cancel = canceled
    root = braked_root(loop, reference, cancel, at_cancel, cancel + 1.0, loop.simulator.control_period)
    replan = ControlAwarePlanner(planning, BUDGET).solve(root.state, scenarios["pipe"].goal)
    assert replan.success, replan.failure_reason
    assert replan.trajectory.t[0] == pytest.approx(root.time)              # it starts at the root's instant
    braked = braked_reference(reference, root.braking, cancel, np.array([root.time]))
    dim = braked.y.shape[1]
    first = replan.trajectory
    # position: the root's tip (forward kinematics) is the braked reference's rest point within the tracking error
    assert np.linalg.norm(first.y[0, :3] - braked.y[0, :3]) < 1e-3
    assert np.abs(first.yd[0, :dim]).max() < 1e-12 and np.abs(braked.yd[0]).max() < 1e-12
    assert np.abs(first.ydd[0, :dim]).max() < 1e-12 and np.abs(braked.ydd[0]).max() < 1e-12
    # the predicted motion continues the braking's: the same state at the root's instant
    assert np.allclose(replan.motion.q[0], root.state.q) and np.allclose(replan.motion.v[0], root.state.v)
    assert replan.stats.min_clearance_m >= scenarios["pipe"].clearance
