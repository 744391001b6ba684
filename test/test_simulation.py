"""Closed-loop simulation: physics of the plant, determinism, and each validity violation."""
import copy
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.simulation.plant import Plant
from aerial_cap_planner.core.model.robot import ArmLimits
from aerial_cap_planner.core.planning.task_space import hover_then_move
from scene_helpers import without_margin

G = 9.81


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_zero_thrust_free_fall_matches_gravity(robot, integrator):
    plant = Plant(robot, integrator=integrator)
    q = robot.configuration([0.0, 0.0, 10.0], [0.1, -0.2, 0.3])
    v = np.zeros(robot.nv)
    dt, n = 1e-3, 1000
    for _ in range(n):
        q, v, a, _ = plant.step(q, v, np.zeros(robot.nu), dt)
    t = n * dt
    assert plant.acceleration(q, v, np.zeros(robot.nu))[0][:3] == pytest.approx(
        robot.base_rotation(q).T @ [0, 0, -G], abs=1e-9)
    drop = 10.0 - q[2]
    expected = 0.5 * G * t ** 2 if integrator == "rk4" else G * dt ** 2 * n * (n + 1) / 2
    assert drop == pytest.approx(expected, rel=1e-9)
    assert drop == pytest.approx(0.5 * G * t ** 2, rel=2e-3)   # both are free fall
    assert np.allclose(q[7:], robot.nominal_posture, atol=1e-9)  # the arm falls with the vehicle


def test_plant_saturates_and_adds_the_disturbance(robot):
    data = robot.create_data()
    q = robot.configuration([0.0, 0.0, 1.0])
    hover = robot.hover_inputs(data, q)
    push = np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    plant = Plant(robot, disturbance=push)
    a, applied = plant.acceleration(q, np.zeros(robot.nv), hover)
    assert np.allclose(applied, hover)
    assert a[0] > 1.0 and abs(a[2]) < 0.1      # pushed along world x (= body x, level)
    a, applied = plant.acceleration(q, np.zeros(robot.nv), hover + 100.0)
    assert np.allclose(applied[:robot.n_rotors], robot.actuation.f_max)
    assert np.allclose(applied[robot.n_rotors:], robot.arm.effort)


def manoeuvre(loop, start, delta, duration=2.0):
    tip = loop.plant_model.end_effector(loop.plant_model.create_data(), start.q).position
    x0 = loop.search_point(tip)
    return hover_then_move(loop.task_space, x0, x0 + np.asarray(delta), 0.2, duration, settle=0.3)


def test_identical_inputs_give_identical_outputs(scenarios, start_states):
    loop = ClosedLoop.build(scenarios["pipe"])
    reference = manoeuvre(loop, start_states["pipe"], [0.5, 0.4])
    first = loop.simulator.run(start_states["pipe"], reference)
    second = ClosedLoop.build(scenarios["pipe"]).simulator.run(start_states["pipe"], reference)
    for field in ("t", "q", "v", "v_dot", "u", "tip", "task_error"):
        assert np.array_equal(getattr(first, field), getattr(second, field)), field
    assert np.array_equal(first.final.controller.vector, second.final.controller.vector)


def test_continuing_from_the_final_state_equals_one_run(scenarios, start_states):
    """A planner vertex stores the closed-loop state; splitting a motion there changes nothing."""
    loop = ClosedLoop.build(scenarios["cluttered"])
    reference = manoeuvre(loop, start_states["cluttered"], [0.6, 0.3])
    whole = loop.simulator.run(start_states["cluttered"], reference)
    k = 1200
    first = loop.simulator.run(start_states["cluttered"], reference_slice(reference, 0, k + 1))
    second = loop.simulator.run(first.final, reference_slice(reference, k, None))
    assert np.array_equal(second.final.q, whole.final.q)
    assert np.array_equal(second.final.controller.vector, whole.final.controller.vector)


def reference_slice(reference, a, b):
    from aerial_cap_planner.core.control.tasks import TaskReference
    return TaskReference(reference.t[a:b], reference.y[a:b], reference.yd[a:b], reference.ydd[a:b])


def loop_with(scenario, plant_changes=None, limits=None):
    """A closed loop whose plant has modified limits (built before the simulator reads them)."""
    loop = ClosedLoop.build(scenario)
    robot = copy.copy(loop.plant_model)
    if limits:
        robot.limits = replace(robot.limits, **limits)
    for key, value in (plant_changes or {}).items():
        setattr(robot, key, value)
    loop.simulator.__init__(robot, loop.controller, loop.checker, loop.simulator.config)
    return loop


def expect(result, kind):
    assert result.violation is not None, "no violation detected"
    assert result.violation.kind == kind, str(result.violation)
    assert result.final.t == pytest.approx(result.violation.time, abs=0.011)  # stopped at the violation
    return result.violation


def test_detects_collision(scenarios, start_states):
    loop = ClosedLoop.build(without_margin(scenarios["pipe"]))   # with the margin, `clearance` comes first
    # straight along the top of the pipe into the valve actuator
    violation = expect(loop.simulator.run(start_states["pipe"], manoeuvre(loop, start_states["pipe"], [1.2, 0.0])),
                       "collision")
    assert "valve" in violation.detail


def test_detects_joint_limit(scenarios, start_states):
    start = start_states["cluttered"]
    arm = ArmLimits(start.q[7:] - 0.05, start.q[7:] + 0.05, np.full(2, 3.0), np.array([2.0, 1.0]))
    loop = loop_with(scenarios["cluttered"], {"arm": arm})
    violation = expect(loop.simulator.run(start, height_change(loop, start, -0.1)), "joint_limit")
    assert "arm_joint" in violation.detail


def height_change(loop, start, dz):
    loop.set_task_space(loop.task_space.with_extra("base_height"))
    tip = loop.plant_model.end_effector(loop.plant_model.create_data(), start.q).position
    x0 = loop.search_point(tip, start.q)
    return hover_then_move(loop.task_space, x0, x0 + np.array([0.0, 0.0, dz]), 0.1, 1.0)


def test_detects_velocity_limit(scenarios, start_states):
    loop = loop_with(scenarios["cluttered"], limits={"base_linear_velocity": 0.2})
    violation = expect(loop.simulator.run(start_states["cluttered"],
                                          manoeuvre(loop, start_states["cluttered"], [1.0, 0.0])), "velocity_limit")
    assert violation.value > 0.2


def test_detects_input_saturation(scenarios, start_states):
    loop = ClosedLoop.build(scenarios["cluttered"])
    violation = expect(loop.simulator.run(start_states["cluttered"],
                                          manoeuvre(loop, start_states["cluttered"], [2.0, 0.0], 0.4)),
                       "input_saturation")
    assert "thrust" in violation.detail or "torque" in violation.detail


def test_detects_tracking_error(scenarios, start_states):
    """10 % too heavy: the tip sags about 3 mm before the integral action catches up; bound it at 1 mm."""
    from aerial_cap_planner.core.model.robot import ModelError
    loop = ClosedLoop.build(scenarios["cluttered"], plant_error=ModelError(mass_scale=1.1))
    loop.plant_model.limits = replace(loop.plant_model.limits, tracking_error=1e-3)
    violation = expect(loop.simulator.run(start_states["cluttered"],
                                          manoeuvre(loop, start_states["cluttered"], [0.5, 0.0])), "tracking_error")
    assert violation.value > loop.plant_model.limits.tracking_error


def test_detects_low_manipulability(scenarios, start_states):
    loop = loop_with(scenarios["cluttered"], limits={"manipulability": 0.07})
    violation = expect(loop.simulator.run(start_states["cluttered"],
                                          manoeuvre(loop, start_states["cluttered"], [0.5, 0.0])), "manipulability")
    assert violation.time == 0.0


def yoshikawa(robot, q) -> float:
    """sqrt(det(J_A^T J_A)) of the arm columns of the tip's linear Jacobian (Pinocchio's, not the kernels')."""
    jacobian = pin.computeFrameJacobian(robot.model, robot.model.createData(), q, robot.ee_frame_id,
                                        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3, 6:]
    return float(np.sqrt(np.linalg.det(jacobian.T @ jacobian)))


def test_detects_low_manipulability_when_the_arm_straightens(scenarios, start_states):
    """The arm pulled towards its singularity (elbow q2 -> 0, a nominal posture near it): the violation fires when
    the measure crosses the bound during the motion, not at t = 0."""
    from aerial_cap_planner.core.control.controllers import TaskController
    scenario, start = scenarios["cluttered"], start_states["cluttered"]
    free = ClosedLoop.build(scenario)
    straightening = TaskController(free.controller.robot, free.controller.task, yaw_nominal=scenario.base_yaw,
                                   nominal_posture=np.array([start.q[7], 0.05]))
    hold = manoeuvre(free, start, [0.0, 0.0], duration=1.0)
    unchecked = replace(free.simulator.config, stop_at_violation=False)
    free.simulator.__init__(free.plant_model, straightening, free.checker, unchecked)
    trace = free.simulator.run(start, hold)
    measure = np.array([yoshikawa(free.plant_model, q) for q in trace.q])
    assert measure[-1] < 0.5 * measure[0]                   # the arm does straighten
    bound = 0.5 * (measure[0] + measure[-1])
    bounded = copy.copy(free.plant_model)
    bounded.limits = replace(bounded.limits, manipulability=bound)
    free.simulator.__init__(bounded, straightening, free.checker, replace(unchecked, stop_at_violation=True))
    violation = expect(free.simulator.run(start, hold), "manipulability")
    crossing = trace.t[np.argmax(measure < bound)]          # first record below the bound, by the oracle
    assert violation.time > 0.0
    assert violation.time == pytest.approx(crossing, abs=0.011)          # the same 10 ms check grid
    assert violation.value < bound and violation.value == pytest.approx(
        yoshikawa(bounded, trace.q[np.argmin(np.abs(trace.t - violation.time))]), rel=1e-6)


def test_control_rate_is_a_whole_number_of_plant_steps_dividing_the_check_period():
    from aerial_cap_planner.core.simulation.simulator import control_steps
    assert control_steps(1000.0, 1e-3, 10) == 1
    assert control_steps(200.0, 1e-3, 10) == 5
    with pytest.raises(ValueError, match="whole number of plant steps"):
        control_steps(250.0, 1e-3, 10)          # 4 ms does not divide the 10 ms check period
    with pytest.raises(ValueError, match="whole number of plant steps"):
        control_steps(300.0, 1e-3, 10)


def test_the_prediction_is_the_execution_of_a_sampled_controller(scenarios, start_states):
    """The closed loop the planner predicts (controller every controller.rate period, zero-order hold over the
    plant steps) equals the loop of controller_node on simulator_node: TaskController.step on the state at each
    period's start, u held, Plant.step every 1 ms. And 1 kHz stays available as a robot setting."""
    loop = ClosedLoop.build(scenarios["pipe"])
    start = start_states["pipe"]
    n, dt = loop.simulator.control_every, loop.simulator.config.dt
    assert n * dt == pytest.approx(1.0 / loop.plant_model.gains.rate) and n > 1
    reference = manoeuvre(loop, start, [0.3, 0.2], duration=1.0)
    predicted = loop.simulator.run(start, reference)
    assert predicted.valid, predicted.violation
    executing = ClosedLoop.build(scenarios["pipe"])
    ctrl, plant = executing.controller, Plant(executing.plant_model, (0.0,) * 6, "euler")
    ctrl.state = start.controller.copy()
    q, v = start.q.copy(), start.v.copy()
    packed = reference.packed()
    for k in range(reference.t.shape[0] - 1):
        if k % n == 0:
            u, _ = ctrl.step(q, v, packed[k], n * dt)
        q, v, _, _ = plant.step(q, v, u, dt)
    assert np.abs(q - predicted.final.q).max() < 1e-9
    assert np.abs(ctrl.state.vector - predicted.final.controller.vector).max() < 1e-9

    fast = copy.copy(scenarios["pipe"].robot)
    fast.gains = replace(fast.gains, rate=1000.0)
    kilohertz = ClosedLoop.build(replace(scenarios["pipe"], robot=fast))
    assert kilohertz.simulator.control_every == 1
    at_1khz = kilohertz.simulator.run(start, reference)
    assert at_1khz.valid and not np.array_equal(at_1khz.final.q, predicted.final.q)
    assert at_1khz.max_tip_error < predicted.max_tip_error < 1e-3
