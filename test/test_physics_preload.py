"""Contact preload (core/physics/preload.py): the tip reference pressed into the surface, and its effect on MuJoCo.

The pressed reference must be the reference of the surface offset inwards by the depth (TaskSpace on
`surface.offset_by(-depth)`), position, velocity and acceleration, for every surface kind: exactly when the
task carries the pointing rows (-n and its derivatives), to the central differences' O(STEP^2) otherwise (1e-10 m
measured on pipe; bound 1e-8 m, while a missing velocity or acceleration term is depth * |p_dot| / r ~ 1e-4).
On MuJoCo (no disturbance, friction 0) a short surface move with the paper's reference (depth 0) has the
tip-surface normal force zero whenever the sphere does not penetrate (67-81 % positive measured); with the
preload it must be positive >= 99 % of the move, the executed tip within 1 mm of the planned one.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aerial_cap_planner.core.physics.execution import execute_on_mujoco
from aerial_cap_planner.core.physics.mujoco_plant import MujocoPlant
from aerial_cap_planner.core.physics.preload import press, press_task
from aerial_cap_planner.core.planning.task_space import TaskSpace, hover_then_move
from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.simulation.simulator import SimulationConfig

DEPTH = 5e-5        # bench-physics' default


def _rows(task_space: TaskSpace, x, xd, xdd) -> np.ndarray:
    extra = np.zeros((x.shape[0], task_space.dim - 2))
    return task_space.reference(np.arange(x.shape[0]) * 0.01, np.hstack([x, extra]), np.hstack([xd, extra]),
                                np.hstack([xdd, extra])).packed()


@pytest.mark.parametrize("name, pointing", [
    ("pipe", True), ("pipe", False), ("cluttered", False), ("vertical_wall", True), ("inside_corner", True),
    ("storage_tank", True),
])
def test_pressed_reference_is_the_inward_offset_surfaces(name, pointing):
    scenario = load_scenario(name)
    base = TaskSpace.of(scenario)
    task_space = dataclasses.replace(base, pointing=pointing)
    task = task_space.controller_task()
    rng = np.random.default_rng(4)
    x = rng.uniform(-0.3, 0.3, (5, 2)) + (np.array([0.5, 0.2]) if scenario.surface.kind == "plane" else 0.0)
    xd, xdd = rng.normal(0.0, 0.5, (5, 2)), rng.normal(0.0, 1.0, (5, 2))
    rows = _rows(task_space, x, xd, xdd)
    depth = 1e-3
    pressed = press_task(rows, task, task_space.surface, depth)
    inward = _rows(dataclasses.replace(task_space, surface=task_space.surface.offset_by(-depth)), x, xd, xdd)
    tip = np.r_[0:3, task.dim:task.dim + 3, 2 * task.dim:2 * task.dim + 3]
    np.testing.assert_allclose(pressed[:, tip], inward[:, tip], rtol=0, atol=1e-8)
    others = np.setdiff1d(np.arange(rows.shape[1]), tip)
    np.testing.assert_array_equal(pressed[:, others], rows[:, others])
    # the tip moved by the depth, along the inward normal
    assert np.allclose(np.linalg.norm(pressed[:, 0:3] - rows[:, 0:3], axis=1), depth)
    assert np.all(task_space.surface.signed_distance(pressed[:, 0:3]) < -0.9 * depth)


def test_zero_depth_is_the_reference_and_one_row_works():
    scenario = load_scenario("pipe")
    task_space = TaskSpace.of(scenario)
    task = task_space.controller_task()
    rows = _rows(task_space, np.array([[0.1, 0.2], [0.2, 0.3]]), np.ones((2, 2)), np.ones((2, 2)))
    same = press_task(rows, task, task_space.surface, 0.0)
    np.testing.assert_array_equal(same, rows)
    assert same is not rows
    one = press(rows[0], task.dim, task_space.surface, DEPTH)
    np.testing.assert_array_equal(one, press(rows, task.dim, task_space.surface, DEPTH)[0])


@pytest.fixture(scope="module")
def pipe_move():
    scenario = load_scenario("pipe")
    loop = ClosedLoop.build(scenario, config=SimulationConfig(dt=1e-3, check_every=10, stop_at_violation=False))
    start = loop.start_state()
    x0 = loop.search_point(scenario.start_tip)
    reference = hover_then_move(loop.task_space, x0, x0 + np.array([0.2, 0.3]), 1.0, 1.5, 1e-3, 0.5)
    return scenario, loop, start, reference


def _execute(pipe_move, depth: float):
    scenario, loop, start, reference = pipe_move
    contact = dataclasses.replace(scenario.robot.contact, friction=0.0)
    plant = MujocoPlant(scenario.robot, scenario.obstacles, dt=1e-3, contact_properties=contact)
    run = execute_on_mujoco(loop, plant, start, reference, 1e-3, record_every=5, contact_preload=depth)
    moving = run.t >= start.t + 0.5       # after the first half second of hold (the start has zero force)
    return run, moving


def test_preload_keeps_the_normal_force_positive_on_a_surface_move(pipe_move):
    run, moving = _execute(pipe_move, DEPTH)
    share = float((run.normal_force[moving] > 0.0).mean())
    assert share >= 0.99, share
    assert run.tip_error.max() <= 1e-3          # against the planned (unpressed) tip
    assert not run.collisions
    assert np.all(run.in_contact[moving])


def test_without_preload_the_force_comes_and_goes(pipe_move):
    """The ablation: the paper's reference, tip exactly on the surface, no force loop."""
    run, moving = _execute(pipe_move, 0.0)
    share = float((run.normal_force[moving] > 0.0).mean())
    assert share < 0.95, share
    assert run.normal_force.max() < 0.05     # millinewtons where it touches


def test_every_inspection_wall_is_the_tips_surface():
    """inside_corner inspects two walls: the tip on the second (south) wall is the task's contact, not a collision
    (bench-physics counted it as one before: 1 collision and 27.8 % positive normal force at level none)."""
    from aerial_cap_planner.core.physics.mujoco_plant import _tip_on_surface
    scenario = load_scenario("inside_corner")
    plant = MujocoPlant(scenario.robot, scenario.obstacles, dt=1e-3)
    scene = plant.scene
    walls = {scene.geom_label[g]: g for g in scene.inspection_geoms}
    assert set(walls) == {"west_wall", "south_wall"}
    body = scene.geom_label.index("body")
    for wall in walls.values():
        assert _tip_on_surface(scene, scene.tip_geom, wall) and _tip_on_surface(scene, wall, scene.tip_geom)
        assert not _tip_on_surface(scene, body, wall)
