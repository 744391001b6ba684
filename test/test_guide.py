"""The geometric lead (core/planning/guide.py): where the robot fits, a path through a door, and a search that
stays control-aware with guidance on and off."""
import numpy as np
import pytest
import yaml

from aerial_cap_planner.core.planning.guide import compute_lead
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.plan.verification import replay_from_file_samples
from aerial_cap_planner.core.scene.scenario import load_scenario, parse_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop

# Two 2.4 m x 2.4 m rooms joined by a 1.0 m door (the vehicle is 0.72 m across) between y = 0.2 and y = 1.2.
NARROW_DOOR = yaml.safe_load("""
name: narrow_door_test
obstacles:
  - {name: floor, type: plane, normal: [0, 0, 1], offset: 0.0, inspection: true}
  - {name: wall_north, type: box, size: [5.2, 0.2, 2.5], position: [0.0, 1.3, 1.25]}
  - {name: wall_south, type: box, size: [5.2, 0.2, 2.5], position: [0.0, -1.3, 1.25]}
  - {name: wall_west, type: box, size: [0.2, 2.4, 2.5], position: [-2.5, 0.0, 1.25]}
  - {name: wall_east, type: box, size: [0.2, 2.4, 2.5], position: [2.5, 0.0, 1.25]}
  - {name: divider, type: box, size: [0.2, 1.4, 2.5], position: [0.0, -0.5, 1.25]}
  - {name: lintel, type: box, size: [0.2, 1.0, 1.5], position: [0.0, 0.7, 1.75]}
task:
  region: {min: [-2.2, -1.0], max: [2.2, 1.0]}
  workspace: {min: [-2.3, -1.1, -0.05], max: [2.3, 1.1, 0.1]}
  limits: {velocity: [0.6, 0.6], acceleration: [1.0, 1.0], jerk: [4.0, 4.0], snap: [20.0, 20.0]}
initial_state: {tip: [-1.5, -0.6, 0.0]}
goal: [1.6, -0.6, 0.0]
""")
DOOR_Y = (0.2, 1.2)


@pytest.fixture(scope="module")
def door():
    scenario = parse_scenario(NARROW_DOOR)
    loop = ClosedLoop.build(scenario)
    return scenario, loop, loop.start_state()


def _lead(loop, start, goal):
    planner = ControlAwarePlanner(loop)
    s0 = loop.task_space.coordinates(loop.plant_model.end_effector(loop.plant_model.create_data(), start.q).position)
    return compute_lead(loop, start.q, s0, planner.goal_point(goal), planner.space.lower[:2],
                        planner.space.upper[:2])


def test_the_lead_goes_through_the_door_and_every_point_fits(door):
    scenario, loop, start = door
    lead = _lead(loop, start, scenario.goal)
    assert lead is not None
    np.testing.assert_allclose(lead.tips[-1], scenario.tip_surface.point(loop.task_space.coordinates(scenario.goal)))
    # Where the lead crosses the divider's plane (x = 0), it is inside the door, with the vehicle centred enough.
    i = int(np.argmin(np.abs(lead.tips[:, 0])))
    assert DOOR_Y[0] < lead.tips[i, 1] < DOOR_Y[1]
    # Every lead point is a valid rest configuration of the real closed loop (not only of the moved template).
    for tip in lead.tips[1:-1:3]:
        assert loop.state_problem(loop.rest_state(tip).q) is None
    # The lead is longer than the straight line: it detours through the door.
    assert lead.length_m > np.linalg.norm(lead.tips[-1] - lead.tips[0]) + 0.5


def test_where_the_nominal_posture_does_not_pass_the_lead_is_the_tips():
    """low_passage: the vehicle passes under the beam only by lowering itself (flexible task): the robot's
    footprint finds no lead, so the lead is the one of the tip alone, which the beam does not block."""
    scenario = load_scenario("low_passage")
    loop = ClosedLoop.build(scenario)
    lead = _lead(loop, loop.start_state(), scenario.goal)
    assert lead is not None and lead.footprint == "tip"
    beam = next(o for o in scenario.obstacles if o.name == "beam")
    under = np.abs(lead.tips[:, 0] - beam.placement.translation[0]) < 0.5 * beam.size[0]
    assert under.any()
    # the robot at its nominal posture does not fit there: that is why the robot footprint found no lead
    problems = [loop.state_problem(loop.rest_state(tip).q) for tip in lead.tips[under]]
    assert all(p is not None for p in problems)


def test_in_a_narrow_passage_the_samples_stay_within_it():
    """pipe with the default margin: past the valve the robot fits only in a band of the angle a few cm wide; the
    lead's spread and reach there shrink to that width, and the samples drawn there move along the lead."""
    from aerial_cap_planner.core.planning.guide import GuideConfig
    scenario = load_scenario("pipe")
    assert scenario.clearance == pytest.approx(0.05)
    loop = ClosedLoop.build(scenario)
    lead = _lead(loop, loop.start_state(), scenario.goal)
    assert lead is not None and lead.footprint == "robot"
    config = GuideConfig()
    at_valve = np.abs(lead.points[:, 0]) < 0.1
    assert at_valve.any() and np.all(lead.width[at_valve] < 0.05)
    assert np.all(lead.spread[at_valve] < 0.02) and np.all(lead.reach[at_valve] < 0.05)
    assert lead.spread.max() <= config.spread and lead.spread.max() > 0.05
    assert all(lead.narrow(int(j), config) for j in np.flatnonzero(at_valve))
    # every lead point by the valve is a valid rest state of the real closed loop
    for tip in lead.tips[at_valve]:
        assert loop.state_problem(loop.rest_state(tip).q) is None
    # with narrow off, the spread is the configured one everywhere
    from dataclasses import replace
    planner = ControlAwarePlanner(loop)
    s0 = loop.task_space.coordinates(loop.plant_model.end_effector(loop.plant_model.create_data(),
                                                                   loop.start_state().q).position)
    wide = compute_lead(loop, loop.start_state().q, s0, planner.goal_point(scenario.goal), planner.space.lower[:2],
                        planner.space.upper[:2], replace(config, narrow="off"))
    assert np.all(wide.spread == config.spread) and not any(wide.narrow(j, replace(config, narrow="off"))
                                                            for j in range(len(wide.points)))


@pytest.mark.slow
@pytest.mark.parametrize("guide", ["lead", "lazy", "off"])
def test_guided_and_uniform_search_both_find_valid_plans(door, guide):
    scenario, loop, start = door
    planner = ControlAwarePlanner(loop, PlannerConfig(seed=1, time_limit=120.0, guide=guide))
    planner.warm_up(start)      # numba compiles outside the budget (minutes on a loaded machine)
    plan = planner.solve(start, scenario.goal)
    assert plan.success, plan.failure_reason
    assert (plan.stats.guide is None) == (guide == "off")
    if guide == "lazy":
        # computed only once the search had stalled for guide_stall iterations (the door stalls it)
        assert plan.stats.guide["iteration"] >= PlannerConfig().guide_stall
    # Vertices are only ever created by the closed-loop steering: the plan re-executes as predicted.
    replay = replay_from_file_samples(loop, plan)
    assert replay["valid"] and replay["max_tip_deviation_m"] < 1e-6


def test_where_a_lowered_vehicle_passes_the_lead_holds_the_postures_that_fit():
    """low_passage: the nominal posture does not pass under the beam; the posture footprint lowers the vehicle
    (its flexible component) and the lead keeps, under the beam, a height range in which the real closed loop
    rests validly, below the nominal height. With the posture footprint off the lead is the tip's."""
    from dataclasses import replace
    from aerial_cap_planner.core.planning.guide import FlexibleRange, GuideConfig
    scenario = load_scenario("low_passage")
    loop = ClosedLoop.build(scenario)
    start = loop.start_state()
    planner = ControlAwarePlanner(loop)
    s0 = loop.task_space.coordinates(loop.plant_model.end_effector(loop.plant_model.create_data(), start.q).position)
    component = scenario.flexible[0]
    flexible = (FlexibleRange(component.name, component.minimum, component.maximum),)

    def lead_with(config):
        return compute_lead(loop, start.q, s0, planner.goal_point(scenario.goal), planner.space.lower[:2],
                            planner.space.upper[:2], config, flexible=flexible)

    lead = lead_with(GuideConfig())
    assert lead is not None and lead.footprint == "posture" and lead.posture_level == 1
    beam = next(o for o in scenario.obstacles if o.name == "beam")
    under = np.abs(lead.tips[:, 0] - beam.placement.translation[0]) < 0.5 * beam.size[0]
    assert under.any() and lead.needs_posture[under].all() and not lead.needs_posture[[0, -1]].any()
    nominal_height = start.q[2]
    extended = loop.task_space.with_extra(component.name)
    with loop.switching_task_space(loop.task_space):
        loop.set_task_space(extended)
        for tip, (low, high) in zip(lead.tips[under], lead.posture_range[under, 0]):
            assert component.minimum <= low <= high < nominal_height - 0.05
            rest = loop.rest_state(tip, extras=np.array([0.5 * (low + high)]))
            assert loop.state_problem(rest.q) is None
    # where the nominal posture fits, the whole range is the search's to choose
    free = ~lead.needs_posture
    np.testing.assert_allclose(lead.posture_range[free, 0], [[component.minimum, component.maximum]] * free.sum())
    assert lead_with(replace(GuideConfig(), posture="off")).footprint == "tip"


def test_a_posture_lead_starts_the_search_with_the_flexible_components():
    """guide_posture on: the search space has the vehicle height from iteration 0 (not after a stall); off (or the
    flexible task off): it starts with the tip's coordinates only."""
    scenario = load_scenario("low_passage")
    loop = ClosedLoop.build(scenario)
    start = loop.start_state()

    def first_changes(**options):
        plan = ControlAwarePlanner(loop, PlannerConfig(max_iterations=1, **options)).solve(start, scenario.goal)
        return plan.stats.enlargements, plan.stats.guide

    changes, guide = first_changes()
    assert guide["footprint"] == "posture" and guide["posture_components"] == ["base_height"]
    assert changes and changes[0]["kind"] == "lead" and changes[0]["iteration"] == 0
    assert changes[0]["components"] == ["base_height"]
    for options in ({"guide_posture": "off"}, {"flexible": "off"}):
        changes, guide = first_changes(**options)
        assert guide["footprint"] == "tip" and not changes


def test_along_a_posture_lead_the_flexible_components_are_sampled_within_the_postures_that_fit():
    """Samples drawn along the lead where the nominal posture does not fit carry a vehicle height within the span
    the lead found there and a zero height rate (held: a random rate would carry the vehicle out of the band);
    elsewhere the height is drawn over its whole range."""
    from aerial_cap_planner.core.plan.result import PlanStats
    from aerial_cap_planner.core.planning.planner import _Search
    scenario = load_scenario("low_passage")
    loop = ClosedLoop.build(scenario)
    planner = ControlAwarePlanner(loop, PlannerConfig(guide_bias=1.0, goal_bias=0.0))
    with loop.switching_task_space(planner.space.task_space(0)):
        search = _Search(planner, loop.start_state(), planner.goal_point(scenario.goal), PlanStats(), None)
    lead, D = search.lead, planner.space.dim
    assert lead.footprint == "posture"
    component = scenario.flexible[0]
    for j in (int(np.flatnonzero(lead.needs_posture)[2]), 3):
        lead.sample = lambda rng, config, j=j: j            # every sample drawn around lead point j
        samples = np.array([search._sample()[0] for _ in range(200)])
        heights, rates = samples[:, 2], samples[:, D + 2]
        if lead.needs_posture[j]:
            low, high = lead.posture_range[j, 0]
            assert high < loop.start_state().q[2] - 0.05
            assert np.all((heights >= low) & (heights <= high)) and np.all(rates == 0.0)
        else:
            assert heights.min() < component.minimum + 0.05 and heights.max() > component.maximum - 0.05
            assert np.abs(rates).max() > 0.0


def test_a_failed_query_says_when_the_lead_found_no_path_for_the_robot():
    """vertical_wall with a level vehicle (auto_posture off) has no solution at its 0.05 m margin (docs/planner.md):
    the lead finds a path for the tip only, and the failure reason says so; at 0.03 m the robot's footprint has one,
    and no such hint is given."""
    from dataclasses import replace
    scenario = load_scenario("vertical_wall")
    budget = PlannerConfig(max_iterations=30, auto_posture="off")
    for clearance, hinted in ((0.05, True), (0.03, False)):
        loop = ClosedLoop.build(replace(scenario, clearance=clearance))
        plan = ControlAwarePlanner(loop, budget).solve(loop.start_state(), scenario.goal)
        assert plan.stats.guide["footprint"] == ("tip" if hinted else "robot")
        if not plan.success:
            assert ("only for the tip alone: the query may have no solution at clearance "
                    f"{clearance:.3f} m" in plan.failure_reason) == hinted, plan.failure_reason
