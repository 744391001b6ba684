"""Gamma_IK + Gamma_DY (Sec. V): tracking on each scenario's surface, robustness, flexible task, saturation."""
import numpy as np
import pytest

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.model.robot import ModelError
from aerial_cap_planner.core.simulation.simulator import SimulationConfig
from aerial_cap_planner.core.planning.task_space import hover_then_move

# Tracking only: obstacles are not the controller's business.
NO_COLLISIONS = SimulationConfig(check_collisions=False, stop_at_violation=False)


def one_metre_reference(loop, start, duration=3.0, settle=2.0):
    """A 1 m minimum-jerk move of the tip along the surface (axial for a pipe, along x on a floor)."""
    x0 = loop.search_point(start_tip(loop, start))
    x1 = x0 + np.array([1.0, 0.0])
    return hover_then_move(loop.task_space, x0, x1, 0.5, duration, settle=settle)


def start_tip(loop, start):
    return loop.plant_model.end_effector(loop.plant_model.create_data(), start.q).position


@pytest.mark.parametrize("name", ["pipe", "cluttered"])
def test_tracks_one_metre_minimum_jerk_below_one_millimetre(name, scenarios, start_states):
    loop = ClosedLoop.build(scenarios[name], config=NO_COLLISIONS)
    result = loop.simulator.run(start_states[name], one_metre_reference(loop, start_states[name]))
    assert result.max_tip_error < 1e-3
    assert result.violation is None
    # the tip really moved a metre along the surface and stayed on it
    assert np.linalg.norm(result.tip[-1] - result.tip[0]) == pytest.approx(1.0, abs=1e-3)
    distance = scenarios[name].tip_surface.signed_distance(result.tip)
    assert np.abs(distance).max() < 1e-3


def test_pipe_task_keeps_the_last_link_normal_to_the_surface(scenarios, start_states):
    loop = ClosedLoop.build(scenarios["pipe"], config=NO_COLLISIONS)
    x0 = loop.search_point(start_tip(loop, start_states["pipe"]))
    reference = hover_then_move(loop.task_space, x0, x0 + np.array([0.4, 0.6]), 0.2, 3.0, settle=0.5)
    result = loop.simulator.run(start_states["pipe"], reference)
    pointing = loop.task_space.controller_task().slice("tip_pointing")
    assert np.abs(result.task_error[:, pointing]).max() < 1e-3   # |a^d - a| in rad, roughly
    assert result.valid


@pytest.mark.parametrize("name", ["pipe", "cluttered"])
def test_bounded_and_converging_with_ten_percent_mass_error(name, scenarios, start_states):
    loop = ClosedLoop.build(scenarios[name], plant_error=ModelError(mass_scale=1.1), config=NO_COLLISIONS)
    result = loop.simulator.run(start_states[name], one_metre_reference(loop, start_states[name], settle=4.0))
    error = result.tip_error
    assert error.max() < 5e-3                     # bounded: a few millimetres at the worst
    settle = result.t > result.t[-1] - 2.0
    assert error[settle].max() < 1e-4             # converged during the final hold
    assert error[-1] < error[settle][0] or error[-1] < 1e-6


def test_flexible_component_added_at_run_time_is_tracked(scenarios, start_states):
    """Vehicle height handed to the controller (Sec. IV): the vehicle lowers while the tip stays put."""
    loop = ClosedLoop.build(scenarios["cluttered"], config=NO_COLLISIONS)
    start = start_states["cluttered"]
    loop.set_task_space(loop.task_space.with_extra("base_height"))
    x0 = loop.search_point(start_tip(loop, start), start.q)
    x1 = x0 + np.array([0.0, 0.0, -0.1])
    result = loop.simulator.run(start, hover_then_move(loop.task_space, x0, x1, 0.2, 2.0, settle=0.5))
    assert result.q[-1, 2] == pytest.approx(start.q[2] - 0.1, abs=1e-3)
    assert result.max_tip_error < 1e-3
    assert result.valid


def test_required_inputs_beyond_bounds_are_reported_not_hidden(scenarios, start_states):
    """A manoeuvre too violent for the rotors: the controller's u leaves [0, f_max], the plant clips it,
    and the verdict says input saturation instead of reporting the motion as tracked."""
    loop = ClosedLoop.build(scenarios["cluttered"], config=NO_COLLISIONS)
    start = start_states["cluttered"]
    x0 = loop.search_point(start_tip(loop, start))
    result = loop.simulator.run(start, hover_then_move(loop.task_space, x0, x0 + np.array([2.0, 0.0]), 0.1, 0.4))
    assert result.violation is not None and result.violation.kind == "input_saturation"
    rotors = loop.plant_model.n_rotors
    outside = (result.u_required[:, :rotors] < 0.0) | (result.u_required[:, :rotors] > loop.plant_model.actuation.f_max)
    assert outside.any()
    assert result.u[:, :rotors].min() >= 0.0 and result.u[:, :rotors].max() <= loop.plant_model.actuation.f_max


def test_compiled_task_codes_are_the_components_table():
    """The compiled kernels branch on the codes of control/tasks.py's components, and each code evaluates its
    own component: f_y(q) of every component alone against its definition measured on a rotated, lifted q."""
    from aerial_cap_planner.core.control import tasks
    from aerial_cap_planner.core.simulation import compiled_loop

    for component in tasks.COMPONENTS.values():
        assert getattr(compiled_loop, component.name.upper()) == component.code
    assert len({c.code for c in tasks.COMPONENTS.values()}) == len(tasks.COMPONENTS)
    yaw, height = 0.7, 1.9
    # a vehicle yawed by `yaw` (quaternion x, y, z, w as Pinocchio stores it), lifted to `height`
    q = np.array([0.3, -0.2, height, 0.0, 0.0, np.sin(0.5 * yaw), np.cos(0.5 * yaw), 0.4, -0.3])
    R_E = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    p_E = np.array([1.0, 2.0, 3.0])
    expected = {"tip_position": p_E, "tip_pointing": R_E[:, 0], "base_height": [height], "base_yaw": [yaw]}
    for name, value in expected.items():
        task = tasks.Task.of(name)
        y = compiled_loop.main_task_values(task.codes, task.dim, p_E, R_E, q)
        np.testing.assert_allclose(y, value, atol=1e-12)
