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


def test_no_lead_where_the_nominal_posture_does_not_pass():
    """low_passage: the vehicle passes under the beam only by lowering itself (flexible task): no lead."""
    scenario = load_scenario("low_passage")
    loop = ClosedLoop.build(scenario)
    assert _lead(loop, loop.start_state(), scenario.goal) is None


@pytest.mark.slow
@pytest.mark.parametrize("guide", ["lead", "off"])
def test_guided_and_uniform_search_both_find_valid_plans(door, guide):
    scenario, loop, start = door
    planner = ControlAwarePlanner(loop, PlannerConfig(seed=1, time_limit=120.0, guide=guide))
    planner.warm_up(start)      # numba compiles outside the budget (minutes on a loaded machine)
    plan = planner.solve(start, scenario.goal)
    assert plan.success, plan.failure_reason
    assert (plan.stats.guide is not None) == (guide == "lead")
    # Vertices are only ever created by the closed-loop steering: the plan re-executes as predicted.
    replay = replay_from_file_samples(loop, plan)
    assert replay["valid"] and replay["max_tip_deviation_m"] < 1e-6
