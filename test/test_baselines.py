"""Baselines (core/baselines) and robustness (core/robustness.py): each runs on a small instance and returns a
well-formed result. Budgets are motion seconds or iterations where the method allows it; the OMPL planners
only take wall-clock budgets, and nothing here asserts on how long anything takes."""
import math

import numpy as np
import pytest

from aerial_cap_planner.core.baselines import kinematic as K
from aerial_cap_planner.core.baselines.execution import MethodResult, goal_on_surface
from aerial_cap_planner.core.baselines.kinodynamic import (
    KinodynamicConfig,
    KinodynamicPlan,
    plan_kinodynamic,
    replay,
    run_kinodynamic,
)
from aerial_cap_planner.core.baselines.nsb import NSBConfig, NSBLayer, run_nsb
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.baselines.robustness import NOMINAL, execute, perturbation
from aerial_cap_planner.core.scene.scenario import load_scenario
from scene_helpers import without_margin

METRIC_KEYS = {"success", "valid", "violation", "reached", "final_tip_distance_m", "max_tip_error_m",
               "max_contact_error_m", "collision", "input_saturation", "bound_violation", "min_clearance_m",
               "path_length_m", "duration_s"}


# The baselines' mechanics on the scenes as designed: no safety margin (scene_helpers.without_margin).
@pytest.fixture(scope="module")
def u_trap():
    return without_margin(load_scenario("u_trap"))


@pytest.fixture(scope="module")
def pipe():
    return without_margin(load_scenario("pipe"))


def _well_formed(result: MethodResult, scenario):
    assert result.scenario == scenario.name
    assert METRIC_KEYS <= set(result.metrics)
    m = result.motion
    assert m.t.shape[0] == m.q.shape[0] == m.tip.shape[0] >= 2
    assert np.all(np.diff(m.t) > 0)
    assert np.all(np.isfinite(m.q))
    assert math.isfinite(result.metrics["final_tip_distance_m"])


# ---------------------------------------------------------------------------------------------------- scenario
def test_u_trap_is_the_cluttered_u_without_clutter(u_trap):
    cluttered = load_scenario("cluttered")
    names = {o.name for o in u_trap.obstacles}
    assert {"u_bottom", "u_north", "u_south", "floor"} <= names
    assert not names & {"crate_1", "crate_2", "column", "shelf"}
    for name in ("u_bottom", "u_north", "u_south"):
        a, b = u_trap.obstacle(name), cluttered.obstacle(name)
        assert a.size == b.size and np.allclose(a.placement.translation, b.placement.translation)
    opening = u_trap.obstacle("u_north").placement.translation[0] - u_trap.obstacle("u_north").size[0] / 2
    closed_end = u_trap.obstacle("u_bottom").placement.translation[0]
    assert u_trap.start_tip[0] < opening and abs(u_trap.start_tip[1]) < 0.7   # in front of the opening
    assert u_trap.goal[0] > closed_end                                           # behind the closed end
    ClosedLoop.build(u_trap).start_state()                                       # a valid start


# ---------------------------------------------------------------------------------------------------- NSB
def test_nsb_runs_and_returns_a_well_formed_result(u_trap):
    result = run_nsb(u_trap, config=NSBConfig(duration=2.0))
    _well_formed(result, u_trap)
    assert result.method == "nsb" and result.info["outcome"] in ("timeout", "goal", "trapped")
    m = result.motion
    goal = goal_on_surface(u_trap, u_trap.goal)
    assert np.linalg.norm(m.tip[-1] - goal) < np.linalg.norm(m.tip[0] - goal) - 0.3   # it heads for the goal
    assert result.metrics["max_contact_error_m"] < 0.01                                # on the floor
    assert result.metrics["valid"], result.metrics["violation"]


def test_nsb_obstacle_task_outranks_the_goal(u_trap):
    """The vehicle 6 cm in front of the U's closed end (inside the safety distance), the goal straight behind
    the wall and the tip already commanded at full speed towards it: the vehicle moves away from the wall."""
    loop = ClosedLoop.build(u_trap)
    robot = u_trap.robot
    q_rest = loop.start_state().q
    offset = robot.end_effector(robot.create_data(), q_rest).position[0] - q_rest[0]   # tip ahead of the vehicle
    body_radius = next(s.dims[0] for s in robot.collision_shapes if s.name == "body")
    wall_face = u_trap.obstacle("u_bottom").placement.translation[0] - u_trap.obstacle("u_bottom").size[0] / 2
    base_x = wall_face - 0.06 - body_radius
    q = loop.rest_state(np.array([base_x + offset, 0.0, 0.0])).q
    assert loop.checker.first_collision(q) is None
    layer = NSBLayer(u_trap, u_trap.goal, NSBConfig())
    layer.s_dot = np.array([0.6, 0.0])
    v = layer.command(q)
    assert layer.active_rows >= 1
    assert (robot.base_rotation(q) @ v[:3])[0] < 0.0        # away from the wall (-x), against the goal's pull


# ---------------------------------------------------------------------------------------------------- kinematic
@pytest.mark.parametrize("name", ["u_trap", "pipe"])
def test_constraint_jacobian_matches_finite_differences(name):
    scenario = load_scenario(name)
    model = K.KinematicModel(scenario)
    x0 = model.x_of(ClosedLoop.build(scenario).start_state().q)
    rng = np.random.default_rng(1)
    for _ in range(3):
        x = x0 + rng.normal(0.0, 0.05, x0.shape)
        J = K.constraint_jacobian(model, x)
        numeric = np.zeros_like(J)
        for i in range(x.shape[0]):
            e = np.zeros_like(x)
            e[i] = 1e-6
            numeric[:, i] = (K.constraint_function(model, x + e) - K.constraint_function(model, x - e)) / 2e-6
        assert np.abs(J - numeric).max() < 1e-6
    # the start (the controller's rest state, tilted by ~1e-3 rad) lies near the level-vehicle constraint
    assert np.abs(K.constraint_function(model, x0)).max() < 1e-2


def test_kinematic_plan_is_on_the_surface_within_limits_and_executes(u_trap):
    """A short hop on the floor away from the U: plan, parameterize, execute both variants."""
    config = K.KinematicConfig(time_limit=20.0, simplify_time=1.0, seed=0)
    goal = np.array([-2.2, 0.6, 0.0])
    plan = K.plan_kinematic(u_trap, goal, config, ("kinematic", "kinematic-joint"))
    assert plan.planned, plan.info
    model = K.KinematicModel(u_trap)
    assert max(abs(K.constraint_function(model, x)[0]) for x in plan.path) < 1e-4
    ref = plan.references["kinematic"]
    assert ref.trajectory_time_s > 0
    v_lim, a_lim = np.array(ref.limits_velocity), np.array(ref.limits_acceleration)
    assert np.all(np.array(ref.max_speed) <= v_lim * (1 + 1e-6))
    assert np.all(np.array(ref.max_acceleration) <= a_lim * (1 + 1e-6))
    for variant in ("kinematic", "kinematic-joint"):
        result = K.run_kinematic(u_trap, goal, config, plan=plan, variant=variant)
        _well_formed(result, u_trap)
        assert result.planned and result.method == variant
        assert result.trajectory_time_s == pytest.approx(ref.trajectory_time_s)


# ---------------------------------------------------------------------------------------------------- kinodynamic
@pytest.mark.parametrize("planner", ["RRT", "KPIECE1", "EST"])
def test_kinodynamic_planners_run_and_report(pipe, planner):
    config = KinodynamicConfig(planner=planner, time_limit=0.5, seed=0)
    plan = plan_kinodynamic(pipe, config=config)
    assert plan.info["propagations"] > 0 and plan.info["validity_calls"] > 0
    result = run_kinodynamic(pipe, config=config, plan=plan)
    assert result.method == f"kinodynamic-{planner}" and result.planning_time_s > 0
    if not result.planned:
        assert "no exact solution" in result.failure_reason
    else:
        _well_formed(result, pipe)


def test_open_loop_replay_of_hover_inputs_stays_put(pipe):
    """The open-loop executor: the hover inputs of the start configuration keep the robot (nearly) at rest."""
    q0 = ClosedLoop.build(pipe).start_state().q
    robot = pipe.robot
    u = robot.hover_inputs(robot.create_data(), q0)
    plan = KinodynamicPlan(True, 0.0, {}, q0, np.array([u, u]), np.array([0.1, 0.1]))
    motion = replay(pipe, plan)
    assert motion.t[-1] == pytest.approx(0.2)
    assert np.linalg.norm(motion.tip[-1] - motion.tip[0]) < 1e-3
    assert motion.violation is None


# ---------------------------------------------------------------------------------------------------- robustness
def test_perturbations_are_the_corners_and_reproducible():
    for seed in range(5):
        p = perturbation(seed)
        e = p.model_error
        assert e.mass_scale in (0.9, 1.1) and e.inertia_scale in (0.8, 1.2)
        assert np.linalg.norm(e.com_offset) == pytest.approx(0.01)
        assert np.linalg.norm(p.disturbance[:3]) == pytest.approx(1.0) and p.disturbance[2] == 0.0
        assert np.linalg.norm(p.disturbance[3:]) == pytest.approx(0.05)
        assert perturbation(seed) == p
    assert NOMINAL.model_error.is_exact() and not any(NOMINAL.disturbance)


def test_control_aware_plan_executes_with_model_error(pipe):
    loop = ClosedLoop.build(pipe)
    config = PlannerConfig(seed=3, time_limit=300.0, max_iterations=1500, record_tree=False)
    plan = ControlAwarePlanner(loop, config).solve(loop.start_state(), pipe.goal)
    assert plan.success, plan.failure_reason
    motion, nominal = execute("control-aware", pipe, plan, NOMINAL, config=config)
    assert METRIC_KEYS <= set(nominal)
    # nominal execution = the planner's prediction
    assert np.abs(motion.tip[-1] - plan.motion.tip[-1]).max() < 1e-9
    assert nominal["success"]
    motion, perturbed = execute("control-aware", pipe, plan, perturbation(0), config=config)
    assert METRIC_KEYS <= set(perturbed)
    assert perturbed["max_tip_error_m"] != nominal["max_tip_error_m"]
    assert math.isfinite(perturbed["min_clearance_m"])
