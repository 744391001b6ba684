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
    planner = ControlAwarePlanner(loop, PlannerConfig(max_iterations=3, time_limit=10.0))
    planner.warm_up(start)          # the kernels compiled outside the budget (a fresh checkout has no numba cache)
    plan = planner.solve(start, free.goal)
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


PITCH = {"component": "base_pitch", "min": -0.15, "max": 0.15, "velocity": 0.3, "acceleration": 0.6, "jerk": 2.0,
         "snap": 10.0}


def _with_flexible(name: str, *entries) -> dict:
    data = yaml.safe_load(load_scenario(name).source.read_text())
    data["task"]["flexible"] = [dict(e) for e in entries]
    return data


def test_tilt_components_are_flexible_components_with_ranges():
    """task.flexible accepts base_pitch and base_roll with their ranges (searched, not wrapped); a range reaching
    the Euler singularity is refused naming the key."""
    scenario = parse_scenario(_with_flexible("vertical_wall", PITCH, dict(PITCH, component="base_roll")))
    space = SearchSpace.of(scenario)
    assert space.names == ("base_pitch", "base_roll") and space.wrap[2:] == (False, False)
    np.testing.assert_allclose(space.lower[2:], [-0.15, -0.15])
    np.testing.assert_allclose(space.upper[2:], [0.15, 0.15])
    assert space.task_space(2).controller_task().names[-2:] == ("base_pitch", "base_roll")
    with pytest.raises(ConfigError, match=r"task.flexible\[0\].max.*base_pitch must stay within"):
        parse_scenario(_with_flexible("vertical_wall", dict(PITCH, max=1.5)))


def test_the_leads_postures_carry_the_pitch_and_a_height_moved_with_the_tip():
    """A posture's guess is the configuration tilted to its pitch (yaw kept); on a wall a posture height found at
    the start's tip is, at a tip 0.3 m higher, 0.3 m higher too (the footprint moves the robot rigidly)."""
    from aerial_cap_planner.core.planning.guide import FlexibleRange, _Footprint, _Posture, _PostureFootprint
    from aerial_cap_planner.core.planning.search_space import euler_zyx
    loop = ClosedLoop.build(parse_scenario(_with_flexible("vertical_wall", PITCH)))
    start = loop.start_state()
    q = _Posture(("base_pitch",), np.array([-0.2])).guess(start.q)
    angles = euler_zyx(loop.plant_model.base_rotation(q), np.zeros(3))[0]
    np.testing.assert_allclose(angles, [0.0, -0.2, 0.0], atol=1e-12)
    s0 = loop.search_point(loop.scenario.start_tip, start.q)[:2]
    nominal = _Footprint(loop, start.q, s0)
    posture = _PostureFootprint(nominal, (FlexibleRange("base_height", 0.5, 2.0),), 5)
    s = s0 + np.array([0.3, 0.4])                        # 0.3 m higher on the wall, 0.4 m along it
    np.testing.assert_allclose(nominal.displacement(s)[2], 0.3, atol=1e-12)
    mask = np.array([False, True, True, False, False])   # heights 0.875 and 1.25 fit at their template
    np.testing.assert_allclose(posture.span(s, mask, False), [[1.175, 1.55]], atol=1e-12)
    np.testing.assert_allclose(posture.span(s, mask, True), [[0.5, 2.0]])    # the nominal posture fits: all


@pytest.fixture(scope="module")
def pitched_plan():
    """A plan on the pipe whose search took over base_pitch right away (stalled after one iteration) and kept it."""
    loop = ClosedLoop.build(parse_scenario(_with_flexible("pipe", PITCH), load_scenario("pipe").source))
    planner = ControlAwarePlanner(loop, PlannerConfig(seed=0, time_limit=120.0, max_iterations=1500,
                                                      stall_iterations=1, shrink_distance=100.0))
    plan = planner.solve(loop.start_state(), loop.scenario.goal)
    assert plan.success, plan.failure_reason
    return loop, planner, plan


def test_a_plan_with_base_pitch_round_trips_through_the_plan_file(pitched_plan, tmp_path):
    """The pitch is planned (finite, within its range, varying) after the switch; the plan file gives the trajectory
    back, and re-executed from its 10 ms samples the plan matches the prediction to < 1e-6 m (the sample at the
    switch of level keeps its rates: no jump in the reference there)."""
    from aerial_cap_planner.core.plan.file_format import read_trajectory, write_plan
    from aerial_cap_planner.core.plan.result import replay
    from aerial_cap_planner.core.plan.verification import max_deviation, replay_from_file_samples
    loop, planner, plan = pitched_plan
    trajectory = plan.trajectory
    assert trajectory.components[-1] == "base_pitch"
    pitched = trajectory.level >= 1
    assert pitched.any() and not pitched.all()
    pitch = trajectory.y[pitched, -1]
    assert np.all(np.isfinite(pitch)) and np.all(np.abs(pitch) <= 0.15 + 1e-9) and np.ptp(pitch) > 0.02
    assert np.all(np.isnan(trajectory.y[trajectory.level == 0, -1][:-1]))
    exact = replay(loop, plan.start, trajectory, planner.space)
    assert exact.valid and max_deviation(exact.t, exact.tip, plan.motion.t, plan.motion.tip) < 1e-9
    from_file = replay_from_file_samples(loop, plan)
    assert from_file["valid"], from_file["violation"]
    assert from_file["max_tip_deviation_m"] < 1e-6
    path = tmp_path / "plan.json"
    write_plan(path, plan, loop.scenario, planner.config)
    back = read_trajectory(path)
    coarse = trajectory.every(0.01)
    assert back.components == coarse.components
    np.testing.assert_array_equal(back.level, coarse.level)
    np.testing.assert_array_equal(np.isnan(back.y), np.isnan(coarse.y))
    np.testing.assert_allclose(back.y, coarse.y, atol=0.0, equal_nan=True)
    np.testing.assert_allclose(back.yd, coarse.yd, atol=0.0, equal_nan=True)


def test_a_plan_with_base_pitch_round_trips_through_the_ros_messages(pitched_plan):
    """The planner node's reference (planned_reference, then the MultiDOFJointTrajectory) carries the pitch in the
    base_link entry, and the controller node reads back the same reference in its task layout."""
    pytest.importorskip("rclpy")
    from aerial_cap_planner.ros import conversions as C
    from aerial_cap_planner.ros.conversions.reference import _pitch
    loop, planner, plan = pitched_plan
    reference, task = C.planned_reference(plan.trajectory, plan.motion, planner.space, loop.plant_model)
    assert task.names == ("tip_position", "tip_pointing", "base_pitch")
    col = task.slice("base_pitch").start
    msg = C.reference_to_msg(reference, task, stamp=4.0, position=plan.start.q[:2])
    assert msg.joint_names == ["end_effector", "base_link"]
    rotations = np.array([[p.transforms[1].rotation.x, p.transforms[1].rotation.y, p.transforms[1].rotation.z,
                           p.transforms[1].rotation.w] for p in msg.points])
    np.testing.assert_allclose(_pitch(rotations), reference.y[:, col], atol=1e-12)
    np.testing.assert_allclose([p.velocities[1].angular.y for p in msg.points], reference.yd[:, col], atol=1e-15)
    base = loop.task_space.controller_task()
    parsed = C.reference_from_msg(msg, base, tuple(c.name for c in loop.scenario.flexible))
    assert parsed.has_base and parsed.task == task
    np.testing.assert_allclose(parsed.reference.y, reference.y, atol=1e-12)
    np.testing.assert_allclose(parsed.reference.yd, reference.yd, atol=1e-12)
    np.testing.assert_allclose(parsed.reference.ydd, reference.ydd, atol=1e-12)


def test_the_benchmark_refuses_a_start_unreachable_at_the_nominal_yaw(tmp_path):
    """`--yaw nominal` on the storage tank: refused before any run (exit 2) with the component named, instead of a
    process pool restarting workers whose start state cannot be solved."""
    import subprocess
    import sys
    result = subprocess.run([sys.executable, "-m", "aerial_cap_planner.cli", "benchmark", "--scenario", "storage_tank",
                             "--yaw", "nominal", "--runs", "2", "--processes", "1", "--out", str(tmp_path)],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 2, result.stderr
    assert "refused: the start is unreachable" in result.stderr and "base_yaw" in result.stderr
    assert not list(tmp_path.iterdir())


def test_a_suite_lists_a_refused_scene_with_its_reason():
    from aerial_cap_planner.commands.benchmark import suite_markdown
    text = suite_markdown("hard", PlannerConfig(), 20, {}, {"storage_tank": "base_yaw: 83 deg off the normal"})
    row = "| `storage_tank` | refused before any run: the start is unreachable (base_yaw: 83 deg off the normal)"
    assert row in text
