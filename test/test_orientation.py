"""The vehicle's orientation in the task (task.yaw): the follow yaw and its chain-rule derivatives, the arm's
plane through the normal along a closed-loop motion round a vertical cylinder, goals unreachable at the nominal
yaw, free yaw as a search dimension, and the inside corner's rounded surface."""
import numpy as np
import pytest
import yaml

from aerial_cap_planner.core.config import ConfigError
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, GoalError, PlannerConfig
from aerial_cap_planner.core.planning.search_space import SearchSpace
from aerial_cap_planner.core.planning.task_space import hover_then_move
from aerial_cap_planner.core.scene.scenario import load_scenario, parse_scenario, with_yaw
from aerial_cap_planner.core.scene.surfaces import CornerSurface, CylinderSurface, follow_yaw
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop, StartStateError

# A bare vertical tank (no ladder, no nozzle): the arm's plane must turn with the shell.
TANK = yaml.safe_load("""
name: bare_tank_test
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0}
  - {name: tank, type: cylinder, radius: 1.2, length: 4.0, position: [0.0, 0.0, 2.0], inspection: true}
task:
  pointing: true
  yaw: follow
  region: {min: [-1.0, -2.2], max: [0.8, 2.2]}
  workspace: {min: [-1.5, -1.5, 0.9], max: [1.5, 1.5, 2.9]}
  limits: {velocity: [0.5, 0.4], acceleration: [1.0, 0.8], jerk: [4.0, 3.2], snap: [20.0, 16.0]}
initial_state: {tip: [-0.155, -1.19, 1.6]}
goal: [-0.155, 1.19, 1.6]
""")


def finite_difference_check(f, derivative, second, t, h=1e-4, tol=(1e-6, 1e-4)):
    """Central differences of the samples f(t) match their first and second derivatives."""
    d1 = (f(t + h) - f(t - h)) / (2 * h)
    d2 = (f(t + h) - 2 * f(t) + f(t - h)) / h ** 2
    assert np.max(np.abs(d1 - derivative(t))) < tol[0]
    assert np.max(np.abs(d2 - second(t))) < tol[1]


def test_the_follow_yaw_reference_matches_its_finite_differences():
    """psi(s(t)) along a trajectory round a vertical cylinder and across a tilted one: the chain-rule rates."""
    rng = np.random.default_rng(3)
    for axis in ([0.0, 0.0, 1.0], [0.643, 0.0, 0.766]):
        surface = CylinderSurface(np.zeros(3), np.asarray(axis), 1.2)
        s0, v, a = np.array([0.1, 1.5]), rng.normal(size=2), rng.normal(size=2)

        def s(t):
            return s0 + np.multiply.outer(t, v) + 0.5 * np.multiply.outer(t * t, a)

        def rates(t, k):
            sd = v + np.multiply.outer(t, a)
            return follow_yaw(surface, s(t), sd, np.broadcast_to(a, sd.shape), branch=np.pi)[k]

        t = np.linspace(0.0, 1.5, 31)
        finite_difference_check(lambda t: follow_yaw(surface, s(t), branch=np.pi), lambda t: rates(t, 1),
                                lambda t: rates(t, 2), t)
    # the vertical cylinder: psi = phi + pi, the arm towards the axis
    vertical = CylinderSurface(np.zeros(3), np.array([0.0, 0.0, 1.0]), 1.2)
    assert follow_yaw(vertical, np.array([0.0, 0.5]), branch=0.0) == pytest.approx(0.5 - np.pi)


@pytest.fixture(scope="module")
def tank():
    scenario = parse_scenario(TANK)
    loop = ClosedLoop.build(scenario)
    return scenario, loop, loop.start_state()


def test_follow_keeps_the_arms_plane_through_the_normal_round_a_vertical_cylinder(tank):
    """Closed loop, tip a third of the way round the tank at 1.6 m: the arm's plane (normal to the body y axis)
    holds the surface normal at every instant, and the reference's yaw columns are psi(s) with their rates."""
    scenario, loop, start = tank
    x0 = loop.search_point(loop.plant_model.end_effector(loop.plant_model.create_data(), start.q).position)
    reference = hover_then_move(loop.task_space, x0, x0 + np.array([0.0, 2.0]), 0.2, 6.0, settle=0.3)
    yaw = loop.task_space.controller_task().slice("base_yaw")
    finite_difference_check(lambda k: reference.y[k, yaw], lambda k: reference.yd[k, yaw] * 1e-3,
                            lambda k: reference.ydd[k, yaw] * 1e-6, np.arange(1, reference.t.shape[0] - 1),
                            h=1, tol=(1e-7, 1e-8))
    motion = loop.simulator.run(start, reference)
    assert motion.valid, motion.violation
    normals = scenario.tip_surface.normal_at(scenario.tip_surface.coordinates(motion.tip))
    body_y = np.array([loop.plant_model.base_rotation(q)[:, 1] for q in motion.q])
    turned = np.unwrap([np.arctan2(R[1, 0], R[0, 0]) for R in map(loop.plant_model.base_rotation, motion.q)])
    assert turned[-1] - turned[0] == pytest.approx(2.0, abs=0.01)          # the vehicle turned with the shell
    assert np.max(np.abs(np.einsum("ij,ij->i", body_y, normals))) < 2e-3     # the arm's plane holds the normal
    assert float(motion.tip_error.max()) < 1e-3


def test_a_goal_unreachable_at_the_nominal_yaw_is_reachable_with_follow():
    """storage_tank's goal: with task.yaw nominal the planner refuses it naming base_yaw; with follow it is a goal."""
    scenario = load_scenario("storage_tank")
    nominal = with_yaw(scenario, "nominal")
    with pytest.raises(GoalError, match="base_yaw"):
        ControlAwarePlanner(ClosedLoop.build(nominal)).check_goal(scenario.goal)
    with pytest.raises(StartStateError, match="base_yaw"):
        ClosedLoop.build(nominal).start_state()
    ControlAwarePlanner(ClosedLoop.build(scenario)).check_goal(scenario.goal)


def test_free_yaw_is_searched_from_the_first_iteration(tank):
    """task.yaw free: the yaw is the first flexible component, level 1 is the lowest searched, and the start rests at
    the follow yaw (the natural posture) with the yaw held by the task."""
    scenario, _, follow_start = tank
    free = with_yaw(scenario, "free")
    space = SearchSpace.of(free)
    assert space.names[0] == "base_yaw" and space.min_level == 1 and space.wrap[2]
    loop = ClosedLoop.build(free)
    start = loop.start_state()
    assert np.allclose(start.q[:7], follow_start.q[:7], atol=1e-4)
    plan = ControlAwarePlanner(loop, PlannerConfig(max_iterations=3, time_limit=10.0)).solve(start, free.goal)
    assert all(change["level"] >= 1 for change in plan.stats.enlargements)
    assert plan.stats.iterations == 3


def test_follow_is_refused_where_the_yaw_is_undefined():
    floor = yaml.safe_load(yaml.safe_dump(TANK))
    floor["obstacles"] = [{"name": "floor", "type": "plane", "normal": [0, 0, 1], "offset": 0.0, "inspection": True}]
    floor["task"].update(region={"min": [-1.0, -1.0], "max": [1.0, 1.0]},
                         workspace={"min": [-2, -2, -0.1], "max": [2, 2, 0.1]})
    floor["initial_state"] = {"tip": [0.0, 0.0, 0.0]}
    floor["goal"] = [0.5, 0.0, 0.0]
    with pytest.raises(ConfigError, match="task.yaw: follow needs a normal that is not"):
        parse_scenario(floor)
    whole = yaml.safe_load(yaml.safe_dump(TANK))
    whole["task"]["region"] = {"min": [-1.0, -3.1], "max": [0.8, 3.1]}
    with pytest.raises(ConfigError, match="task.yaw: follow turns the vehicle"):
        parse_scenario(whole)
    flexible = yaml.safe_load(yaml.safe_dump(TANK))
    flexible["task"]["flexible"] = [{"component": "base_yaw", "min": -1, "max": 1, "velocity": 1, "acceleration": 1,
                                     "jerk": 1, "snap": 1}]
    with pytest.raises(ConfigError, match="base_yaw conflicts"):
        parse_scenario(flexible)


def test_the_rounded_corner_is_smooth_and_inverts():
    """The inside corner: p(s), n(s) and the follow yaw by the chain rule match finite differences across the
    rounding and its seams with the walls; coordinates() inverts point() on the walls and on the rounding."""
    corner = CornerSurface(np.array([1.0, 0.0, 0.0]), 0.0, np.array([0.0, 1.0, 0.0]), 0.0, 1.2, standoff=0.015)
    rng = np.random.default_rng(5)
    for s2 in (-0.9, -0.6, -0.2, 0.0, 0.35, 0.6, 1.1):
        s0, v, a = np.array([1.0, s2]), np.array([0.1, 0.3]), rng.normal(size=2)

        def s(t):
            return s0 + np.multiply.outer(t, v) + 0.5 * np.multiply.outer(t * t, a)

        def point(t, k):
            sd = v + np.multiply.outer(t, a)
            return corner.point(s(t), sd, np.broadcast_to(a, sd.shape))[k]

        t = np.linspace(-0.2, 0.2, 9)
        finite_difference_check(lambda t: corner.point(s(t)), lambda t: point(t, 1), lambda t: point(t, 2), t)
        p = corner.point(s0)
        assert corner.coordinates(p) == pytest.approx(s0, abs=1e-9)
        assert corner.signed_distance(p + 0.1 * corner.normal_at(s0)) == pytest.approx(0.1, abs=1e-9)
    # the normal turns from one wall's to the other's; the profile is tangent to both walls
    assert corner.normal_at(np.array([0.0, -0.7])) == pytest.approx([1.0, 0.0, 0.0])
    assert corner.normal_at(np.array([0.0, 0.7])) == pytest.approx([0.0, 1.0, 0.0], abs=1e-12)
    assert corner.point(np.array([0.0, 0.7]))[1] == pytest.approx(0.015)


def test_an_inside_corner_needs_its_rounding():
    data = yaml.safe_load((load_scenario("inside_corner").source).read_text())
    del data["task"]["corner_length"]
    with pytest.raises(ConfigError, match="task.corner_length"):
        parse_scenario(data)


@pytest.fixture(scope="module")
def pitched_wall():
    """vertical_wall with base_pitch listed as a flexible component; the loop has it in its task."""
    data = yaml.safe_load(load_scenario("vertical_wall").source.read_text())
    data["task"]["flexible"] = [{"component": "base_pitch", "min": -0.6, "max": 0.6, "velocity": 0.3,
                                 "acceleration": 0.6, "jerk": 2.0, "snap": 10.0}]
    loop = ClosedLoop.build(parse_scenario(data))
    start = loop.start_state()
    loop.set_task_space(loop.task_space.with_extra("base_pitch"))
    return loop, start


@pytest.mark.parametrize("pitch, verdict", [(0.2, None), (0.5, "input_saturation")])
def test_a_pitched_hover_within_the_thrust_limits_is_accepted_and_one_beyond_them_refused(pitched_wall, pitch, verdict):
    """The tip held on the wall while the vehicle pitches nose down by 0.2 rad (lowest rotor about 1 N) is valid; by
    0.5 rad a rotor would have to pull (thrust below 0 N): an input saturation, the motion refused."""
    loop, start = pitched_wall
    tip = loop.plant_model.end_effector(loop.plant_model.create_data(), start.q).position
    x0 = loop.search_point(tip, start.q)
    reference = hover_then_move(loop.task_space, x0, x0 + np.array([0.0, 0.0, pitch]), 0.1, 2.0, settle=1.0)
    motion = loop.simulator.run(start, reference)
    if verdict is None:
        assert motion.valid, motion.violation
        R = loop.plant_model.base_rotation(motion.q[-1])
        assert -np.arcsin(R[2, 0]) == pytest.approx(x0[2] + pitch, abs=1e-3)     # the task's pitch, held
        assert motion.u[:, :6].min() > 0.5
    else:
        assert motion.violation.kind == verdict
        assert "thrust" in str(motion.violation)
