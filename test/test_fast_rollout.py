"""The compiled closed loop (ClosedLoopSimulator.run, semi-implicit Euler: kernels.simulate_steps on
rigid_body.py) against the step-by-step reference loop on Pinocchio (ClosedLoopSimulator._run_reference):
same motion to rounding, same verdicts, same records, on both scenarios and on every kind of violation."""
import copy
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.model.robot import ArmLimits, ModelError
from aerial_cap_planner.core.simulation.simulator import ClosedLoopSimulator, SimulationConfig
from aerial_cap_planner.core.planning.task_space import hover_then_move
from aerial_cap_planner.core.control.tasks import TaskReference
from scene_helpers import without_margin

SERIES = ("t", "q", "v", "v_dot", "u", "u_required", "tip", "tip_desired", "task_error", "controller")


def manoeuvre(loop, start, delta, hover=0.2, duration=4.3, settle=0.5):
    tip = loop.plant_model.end_effector(loop.plant_model.create_data(), start.q).position
    x0 = loop.search_point(tip, start.q)
    return hover_then_move(loop.task_space, x0, x0 + np.asarray(delta, dtype=float), hover, duration, settle=settle)


def both(loop, start, reference):
    fast = loop.simulator.run(start, reference)
    slow = loop.simulator._run_reference(start, reference)
    return fast, slow


def assert_same_motion(fast, slow, q_tolerance=1e-9):
    assert fast.steps == slow.steps
    assert fast.final.t == slow.final.t
    for name in SERIES:
        a, b = getattr(fast, name), getattr(slow, name)
        assert a.shape == b.shape, name
        scale = max(1.0, float(np.abs(b).max())) if b.size else 1.0
        tolerance = q_tolerance if name in ("q", "tip", "controller") else 1e-7 * scale
        assert np.abs(a - b).max(initial=0.0) <= tolerance, f"{name}: {np.abs(a - b).max():.3e}"
    assert np.array_equal(fast.t, slow.t)
    assert np.array_equal(fast.tip_desired, slow.tip_desired)
    assert np.abs(fast.final.q - slow.final.q).max() <= q_tolerance
    assert np.abs(fast.final.v - slow.final.v).max() <= 1e-7
    assert np.abs(fast.final.controller.vector - slow.final.controller.vector).max() <= q_tolerance
    assert (fast.violation is None) == (slow.violation is None)
    if fast.violation is not None:
        assert fast.violation.kind == slow.violation.kind
        assert fast.violation.time == slow.violation.time
        assert fast.violation.value == pytest.approx(slow.violation.value, rel=1e-9, abs=1e-12)
        assert fast.violation.limit == slow.violation.limit


@pytest.mark.parametrize("name, delta", [("pipe", [0.6, 0.5]), ("cluttered", [0.8, 0.4])])
def test_five_second_manoeuvre_matches_the_reference(name, delta, scenarios, start_states):
    loop = ClosedLoop.build(scenarios[name], config=SimulationConfig(stop_at_violation=False))
    reference = manoeuvre(loop, start_states[name], delta)
    assert reference.duration == pytest.approx(5.0)
    fast, slow = both(loop, start_states[name], reference)
    assert_same_motion(fast, slow)
    assert fast.steps == 5000 and fast.q.shape[0] == 501
    assert fast.timing["collision"] > 0.0


@pytest.mark.parametrize("name", ["pipe", "cluttered"])
def test_model_error_and_disturbance_match_the_reference(name, scenarios, start_states):
    """A plant heavier than the controller believes (RNEA and ABA share their forward pass: same
    kinematics, other inertias), pushed by a constant wrench."""
    config = SimulationConfig(stop_at_violation=False, check_collisions=False,
                              disturbance=(0.3, -0.2, 0.1, 0.01, 0.02, -0.01))
    loop = ClosedLoop.build(scenarios[name], plant_error=ModelError(1.1, 1.2, (0.01, 0.0, -0.005)), config=config)
    fast, slow = both(loop, start_states[name], manoeuvre(loop, start_states[name], [0.5, 0.2]))
    assert fast.max_tip_error > 1e-4     # the model error is visible
    assert_same_motion(fast, slow)


def test_plant_with_other_kinematics_matches_the_reference(scenarios, start_states):
    """A plant whose arm is mounted 5 mm lower than the controller believes: separate forward passes."""
    loop = ClosedLoop.build(scenarios["cluttered"], config=SimulationConfig(stop_at_violation=False,
                                                                            check_collisions=False))
    plant = copy.copy(loop.plant_model)
    plant.model = loop.plant_model.model.copy()
    joint = plant.model.getJointId("arm_joint_1")
    placement = plant.model.jointPlacements[joint]
    plant.model.jointPlacements[joint] = pin.SE3(placement.rotation, placement.translation + [0.0, 0.0, -0.005])
    loop.simulator = ClosedLoopSimulator(plant, loop.controller, loop.checker, loop.simulator.config)
    start = start_states["cluttered"]
    fast, slow = both(loop, start, manoeuvre(loop, start, [0.4, 0.3], duration=2.0))
    assert fast.max_tip_error > 1e-3
    assert_same_motion(fast, slow)


def test_flexible_task_matches_the_reference(scenarios, start_states):
    """Vehicle height and yaw handed to the controller: seven task rows, one null-space direction."""
    loop = ClosedLoop.build(scenarios["pipe"], config=SimulationConfig(stop_at_violation=False))
    loop.set_task_space(loop.task_space.with_extra("base_height").with_extra("base_yaw"))
    start = start_states["pipe"]
    assert loop.controller.task.rows == 7
    fast, slow = both(loop, start, manoeuvre(loop, start, [0.3, 0.2, -0.05, 0.2], duration=2.0))
    assert_same_motion(fast, slow)


@pytest.mark.parametrize("n_samples", [1, 2, 10, 11, 23])
def test_short_references(n_samples, scenarios, start_states):
    loop = ClosedLoop.build(scenarios["pipe"])
    start = start_states["pipe"]
    reference = manoeuvre(loop, start, [0.05, 0.0], hover=0.0, duration=1.0, settle=0.0)
    part = TaskReference(reference.t[:n_samples], reference.y[:n_samples], reference.yd[:n_samples],
                         reference.ydd[:n_samples])
    fast, slow = both(loop, start, part)
    assert_same_motion(fast, slow)
    assert fast.steps == n_samples - 1


def loop_with(scenario, arm=None, limits=None, plant_error=ModelError(), stop=True):
    loop = ClosedLoop.build(scenario, plant_error=plant_error, config=SimulationConfig(stop_at_violation=stop))
    robot = copy.copy(loop.plant_model)
    if limits:
        robot.limits = replace(robot.limits, **limits)
    if arm is not None:
        robot.arm = arm
    loop.simulator = ClosedLoopSimulator(robot, loop.controller, loop.checker, loop.simulator.config)
    return loop


def height_change(loop, start, dz):
    loop.set_task_space(loop.task_space.with_extra("base_height"))
    return manoeuvre(loop, start, [0.0, 0.0, dz], hover=0.1, duration=1.0, settle=0.0)


VIOLATIONS = {
    "collision": lambda s, st: (loop_with(without_margin(s["pipe"])), st["pipe"], [1.2, 0.0], 2.0),
    "clearance": lambda s, st: (loop_with(s["pipe"]), st["pipe"], [1.2, 0.0], 2.0),     # closer than 5 cm first
    "velocity_limit": lambda s, st: (loop_with(s["cluttered"], limits={"base_linear_velocity": 0.2}),
                                     st["cluttered"], [1.0, 0.0], 2.0),
    "input_saturation": lambda s, st: (loop_with(s["cluttered"]), st["cluttered"], [2.0, 0.0], 0.4),
    "tracking_error": lambda s, st: (loop_with(s["cluttered"], limits={"tracking_error": 1e-3},
                                               plant_error=ModelError(mass_scale=1.1)),
                                     st["cluttered"], [0.5, 0.0], 2.0),
    "manipulability": lambda s, st: (loop_with(s["cluttered"], limits={"manipulability": 0.07}),
                                     st["cluttered"], [0.5, 0.0], 2.0),
}


@pytest.mark.parametrize("stop", [True, False])
@pytest.mark.parametrize("kind", sorted(VIOLATIONS))
def test_violations_match_the_reference(kind, stop, scenarios, start_states):
    loop, start, delta, duration = VIOLATIONS[kind](scenarios, start_states)
    if not stop:
        loop.simulator = ClosedLoopSimulator(loop.simulator.plant.robot, loop.controller, loop.checker,
                                             replace(loop.simulator.config, stop_at_violation=False))
    reference = manoeuvre(loop, start, delta, duration=duration, settle=0.3)
    fast, slow = both(loop, start, reference)
    assert fast.violation is not None and fast.violation.kind == kind, str(fast.violation)
    assert_same_motion(fast, slow)
    assert fast.violation.detail.split()[0] == slow.violation.detail.split()[0]
    if not stop:
        assert fast.steps == reference.t.shape[0] - 1


def test_joint_limit_matches_the_reference(scenarios, start_states):
    start = start_states["cluttered"]
    arm = ArmLimits(start.q[7:] - 0.05, start.q[7:] + 0.05, np.full(2, 3.0), np.array([2.0, 1.0]))
    loop = loop_with(scenarios["cluttered"], arm=arm)
    fast, slow = both(loop, start, height_change(loop, start, -0.1))
    assert fast.violation is not None and fast.violation.kind == "joint_limit"
    assert fast.violation.detail == slow.violation.detail
    assert_same_motion(fast, slow)


def test_the_controller_is_left_in_the_final_state(scenarios, start_states):
    """run leaves the controller's state and task error where the reference loop leaves them."""
    loop = ClosedLoop.build(scenarios["pipe"])
    start = start_states["pipe"]
    reference = manoeuvre(loop, start, [0.3, 0.1], duration=1.0)
    fast = loop.simulator.run(start, reference)
    fast_state, fast_error = loop.controller.state.vector.copy(), loop.controller.task_error.copy()
    loop.simulator._run_reference(start, reference)
    assert np.abs(fast_state - loop.controller.state.vector).max() < 1e-12
    assert np.abs(fast_error - loop.controller.task_error).max() < 1e-12
    assert np.array_equal(fast_state, fast.final.controller.vector)


def test_a_model_without_compiled_kernels_runs_the_reference_loop(scenarios, start_states):
    """A joint type rigid_body.py does not implement leaves TaskController.rigid None: run (and settle)
    fall back to Pinocchio with the same results."""
    loop = ClosedLoop.build(scenarios["cluttered"])
    start = start_states["cluttered"]
    reference = manoeuvre(loop, start, [0.3, 0.1], duration=1.0)
    expected = loop.simulator.run(start, reference)
    loop.controller.rigid = None
    fallback = ClosedLoopSimulator(loop.plant_model, loop.controller, loop.checker, loop.simulator.config)
    assert fallback._loop is None
    assert_same_motion(fallback.run(start, reference), expected)
    assert np.abs(loop.rest_state(start_tip(loop, start)).q - start.q).max() < 1e-9


def start_tip(loop, start):
    return loop.plant_model.end_effector(loop.plant_model.create_data(), start.q).position
