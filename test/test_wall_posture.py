"""The wall's automatic posture components (wall_posture.py) and the lead's solved rest postures (guide.py)."""
import numpy as np
import pytest

from aerial_cap_planner.core.planning.guide import FlexibleRange, GuideConfig, _Footprint, solved_postures
from aerial_cap_planner.core.planning.lead_cache import clear_cache, compute_fast_lead
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.planning.search_space import SearchSpace, euler_zyx
from aerial_cap_planner.core.planning.wall_posture import automatic_components, hover_tilt_range
from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop


@pytest.fixture(scope="module")
def wall():
    scenario = load_scenario("vertical_wall")
    loop = ClosedLoop.build(scenario)
    return scenario, loop, loop.start_state()


def test_a_wall_without_listed_components_searches_the_vehicles_pitch_and_height(wall):
    """vertical_wall (a plane with a horizontal normal, pointing) gets base_pitch within the hover tilt and
    base_height over its tip heights +- the arm's reach, with the tip's vertical limits; floors, pipes and a scene
    that lists its own components do not; auto_posture off leaves the scene's (none)."""
    scenario, loop, _ = wall
    pitch, height = automatic_components(scenario)
    low, high = hover_tilt_range(scenario.robot)
    assert (pitch.name, pitch.minimum, pitch.maximum) == ("base_pitch", low, high)
    assert -0.3 < low < -0.16 and 0.2 < high < 0.5       # nose up must reach the band in front of the conduit
    assert height.name == "base_height" and height.minimum < 0.9 - 0.5 and height.maximum > 2.1 + 0.5
    assert (height.velocity, height.acceleration) == (0.5, 1.0)
    assert SearchSpace.of(scenario).names == ("base_pitch", "base_height")
    assert SearchSpace.of(scenario, automatic=False).names == ()
    assert ControlAwarePlanner(loop, PlannerConfig(auto_posture="off")).space.names == ()
    for name in ("cluttered", "pipe", "storage_tank", "inside_corner"):
        assert automatic_components(load_scenario(name)) == ()
    assert SearchSpace.of(load_scenario("low_passage")).names == ("base_height",)     # its own, listed


def test_the_solved_postures_rest_validly_at_their_values(wall):
    """Every solved posture is a rest configuration with the tip at the template's point, the last link normal to
    the wall, the vehicle at the posture's pitch and height, within the joint limits and manipulability; the band
    in front of the conduit (nose up, 0.13-0.15 m above the tip) is among them."""
    scenario, loop, start = wall
    robot = loop.plant_model
    tip0 = robot.end_effector(robot.create_data(), start.q).position
    nominal = _Footprint(loop, start.q, loop.search_point(tip0, start.q)[:2])
    flexible = tuple(FlexibleRange(c.name, c.minimum, c.maximum) for c in automatic_components(scenario))
    values, rests = solved_postures(nominal, flexible, GuideConfig(posture_angle_step=0.06))
    assert len(values) == len(rests) > 20
    data = robot.create_data()
    for (pitch, height), q in zip(values, rests):
        assert loop.arm_problem(q) is None
        tip = robot.end_effector(data, q)
        np.testing.assert_allclose(tip.position, tip0, atol=1e-3)
        assert tip.rotation[:, 0] @ np.array([1.0, 0.0, 0.0]) == pytest.approx(1.0, abs=1e-4)   # normal to the wall
        assert euler_zyx(robot.base_rotation(q), np.zeros(3))[0][1] == pytest.approx(pitch, abs=1e-3)
        assert q[2] == pytest.approx(height, abs=1e-3)
    dh = values[:, 1] - tip0[2]
    assert np.any((values[:, 0] < -0.16) & (dh > 0.125) & (dh < 0.15))


@pytest.mark.slow
def test_the_lead_on_the_wall_holds_one_posture_that_rests_validly_through_the_passage(wall):
    """The lead of vertical_wall with the automatic posture: a path for the robot at rest (footprint posture, solved),
    needing the posture under the conduit, one held posture there; the robot at rest in it, moved rigidly to every
    lead point that needs it, passes the vertex checks (limits, collision, the 0.05 m margin, manipulability)."""
    scenario, loop, start = wall
    clear_cache()
    planner = ControlAwarePlanner(loop, PlannerConfig())
    robot = loop.plant_model
    tip0 = robot.end_effector(robot.create_data(), start.q).position
    s0 = planner.space.surface_coordinates(tip0)
    goal = planner.space.surface_coordinates(scenario.goal)
    with loop.switching_task_space(planner.space.task_space(0)):
        lead, _ = compute_fast_lead(loop, s0, goal, planner.space.lower[:2], planner.space.upper[:2],
                                    flexible=planner._lead_flexible())
        assert lead is not None and lead.footprint == "posture" and lead.postures_solved
        assert lead.posture_level == 2 and lead.needs_posture.any()
        held = lead.posture_held[lead.needs_posture]
        assert np.all(np.isfinite(held))
        dh = held[:, 1] - lead.tips[lead.needs_posture, 2]
        np.testing.assert_allclose(held[:, 0], held[0, 0])          # one pitch ...
        np.testing.assert_allclose(dh, dh[0], atol=1e-9)           # ... at one height above the tip
        with loop.switching_task_space(planner.space.task_space(2)):
            q = loop.rest_state(lead.tips[np.flatnonzero(lead.needs_posture)[0]], extras=held[0]).q
        for j in np.flatnonzero(lead.needs_posture):
            moved = q.copy()
            moved[:3] += lead.tips[j] - lead.tips[np.flatnonzero(lead.needs_posture)[0]]
            assert loop.state_problem(moved) is None, j


@pytest.mark.slow
def test_vertical_wall_plans_and_its_plan_re_executes_from_the_file(wall):
    """vertical_wall at its 0.05 m margin (0/20 with a level vehicle): planned with the vehicle nose up in front of the
    conduit, keeping the margin, and re-executed from the plan's 10 ms samples valid within 1e-6 m."""
    from aerial_cap_planner.core.plan.verification import replay_from_file_samples
    scenario, loop, start = wall
    planner = ControlAwarePlanner(loop, PlannerConfig(seed=0))
    planner.warm_up(start)
    plan = planner.solve(start, scenario.goal)
    assert plan.success, plan.failure_reason
    assert plan.stats.min_clearance_m >= 0.05
    robot = loop.plant_model
    pitch = [euler_zyx(robot.base_rotation(q), np.zeros(3))[0][1] for q in plan.motion.q[::10]]
    assert min(pitch) < -0.16
    replay = replay_from_file_samples(loop, plan)
    assert replay["valid"], replay["violation"]
    assert replay["max_tip_deviation_m"] < 1e-6
