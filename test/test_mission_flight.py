"""The free flight of a lift (core/mission/flight.py): the free-space task space's properties, and a flight that no
fixed detour clears planned by the control-aware RRT, valid, nothing touched, re-executing from its files."""
import copy

import numpy as np
import pytest

from aerial_cap_planner.commands.mission import FLIGHT_CHOICES
from aerial_cap_planner.core.mission.file import parse_mission
from aerial_cap_planner.core.mission.flight import (
    FLIGHT_MODES,
    FREE_FLIGHT,
    TURN_RATE,
    flight_limits,
    flight_scenario,
)
from aerial_cap_planner.core.mission.legs import Legs
from aerial_cap_planner.core.mission.record import read_legs, reexecute, write_mission
from aerial_cap_planner.core.mission.runner import plan_mission
from aerial_cap_planner.core.planning.planner import PlannerConfig
from aerial_cap_planner.core.planning.search_space import SearchSpace
from aerial_cap_planner.core.planning.task_space import TaskSpace, minimum_jerk
from aerial_cap_planner.core.scene.collision import tip_obstruction
from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.core.scene.surfaces import FreeSpace

START, END = np.array([0.2, 0.4, 1.6]), np.array([2.8, -0.4, 1.4])
D0, D1 = np.array([-0.4, 0.0, -0.9]) / np.hypot(0.4, 0.9), np.array([0.5, 0.0, -0.8]) / np.hypot(0.5, 0.8)
SPACE = FreeSpace(START, END, D0, D1)


def _finite_difference(f, t, h):
    return (f(t + h) - f(t - h)) / (2 * h), (f(t + h) - 2 * f(t) + f(t - h)) / h ** 2


def test_free_space_coordinates_are_the_world_position():
    p = np.array([[0.3, -1.2, 2.0], [4.0, 0.0, 0.1]])
    assert np.array_equal(SPACE.coordinates(p), p)
    assert np.array_equal(SPACE.point(p), p)
    assert np.array_equal(SPACE.signed_distance(p), np.zeros(2))
    assert SPACE.offset_by(0.03) is SPACE                     # the tip centre is the point itself
    assert SPACE.wrap == (False, False, False)
    space = TaskSpace(SPACE, pointing=True)
    assert space.surface_dim == 3 and space.dim == 3


def test_the_pointing_is_held_at_the_ends_and_turned_along_the_chord():
    e = (END - START) / np.linalg.norm(END - START)
    behind, beyond = START - 0.5 * e + [0.0, 0.3, 0.1], END + 0.4 * e
    assert np.allclose(SPACE.normal_at(START), -D0) and np.allclose(SPACE.normal_at(behind), -D0)
    assert np.allclose(SPACE.normal_at(END), -D1) and np.allclose(SPACE.normal_at(beyond), -D1)
    along = START + np.linspace(0.0, 1.0, 41)[:, None] * (END - START)
    d = -SPACE.normal_at(along)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    angle = np.arccos(np.clip(d @ D0, -1.0, 1.0))
    assert np.all(np.diff(angle) >= -1e-12)                   # turned one way, from d0 ...
    assert angle[-1] == pytest.approx(SPACE.turn_angle)      # ... to d1
    assert np.allclose(np.cross(D0, d) @ np.cross(D0, D1), np.linalg.norm(np.cross(D0, d), axis=1)
                       * np.linalg.norm(np.cross(D0, D1)))    # about d0 x d1
    sideways = START + 0.5 * (END - START) + np.cross(e, [0.0, 0.0, 1.0])
    assert np.allclose(SPACE.normal_at(sideways), SPACE.normal_at(START + 0.5 * (END - START)))


def test_the_pointing_derivatives_are_its_time_derivatives_and_within_the_rate_bound():
    """Along a curved path across the whole turn: the chain rule against central differences."""
    def path(t):
        t = np.atleast_1d(t)
        return START + np.outer(t / 4.0, END - START) + 0.3 * np.stack([np.sin(t), np.cos(2 * t), t * 0], axis=1)

    def pointing(t):
        return SPACE.normal_at(path(t))
    t = np.linspace(0.1, 3.9, 60)
    h = 1e-4
    pd, pdd = _finite_difference(path, t, h)
    n, nd, ndd = SPACE.normal_at(path(t), pd, pdd)
    fd, fdd = _finite_difference(pointing, t, h)
    assert np.allclose(n, pointing(t))
    assert np.abs(nd - fd).max() < 1e-6
    assert np.abs(ndd - fdd).max() < 1e-4
    e = (END - START) / SPACE.length
    rate = np.linalg.norm(nd, axis=1)
    assert np.all(rate <= SPACE.turn_angle * 1.875 * np.abs(pd @ e) / SPACE.length + 1e-9)


def test_a_task_space_over_free_space_gives_the_position_and_the_pointing():
    t = np.linspace(0.0, 3.0, 31)
    x, xd, xdd = minimum_jerk(t, START, END, 3.0)
    reference = TaskSpace(SPACE, pointing=True).reference(t, x, xd, xdd)
    assert np.array_equal(reference.y[:, :3], x) and np.array_equal(reference.yd[:, :3], xd)
    assert np.allclose(reference.y[:, 3:6], -SPACE.normal_at(x))
    assert np.allclose(reference.y[0, 3:6], D0) and np.allclose(reference.y[-1, 3:6], D1)
    assert np.allclose(reference.yd[[0, -1], 3:6], 0.0) and np.allclose(reference.ydd[[0, -1], 3:6], 0.0)


def test_the_flight_scene_has_no_inspection_surface_and_the_workspace_as_its_region():
    scenario = load_scenario("tank_room")
    flight = flight_scenario(scenario, SPACE)
    assert not any(o.inspection for o in flight.obstacles)
    assert flight.tip_surface is SPACE
    pipe_top = scenario.tip_surface.point(np.array([0.0, 0.0])) - [0.0, 0.0, 0.1]
    assert tip_obstruction(scenario, pipe_top) is None        # the inspected pipe may take the tip ...
    assert tip_obstruction(flight, pipe_top) == "pipe"        # ... not in flight
    space = SearchSpace.of(flight)
    assert space.dim == 3 and space.names == ()
    assert np.array_equal(space.lower, scenario.limits.workspace_min)
    assert np.array_equal(space.upper, scenario.limits.workspace_max)
    limits = flight_limits(scenario, SPACE)
    e = (END - START) / SPACE.length
    # the fastest admissible motion turns the pointing at most at TURN_RATE
    assert SPACE.turn_angle * 1.875 * (np.abs(e) @ limits.velocity) / SPACE.length <= TURN_RATE[0] + 1e-12


def test_flight_modes_are_those_the_commands_offer():
    assert FLIGHT_CHOICES == FLIGHT_MODES
    with pytest.raises(ValueError, match="flight must be one of"):
        Legs(load_scenario("tank_room"), flight="fly")


def test_a_lift_in_a_scene_whose_yaw_is_not_nominal_is_refused_with_the_reason():
    scenario = load_scenario("storage_tank")                # task.yaw follow
    s = scenario.tip_surface.coordinates(scenario.start_tip)
    mission = parse_mission({"scenario": "storage_tank", "targets": [
        {"name": "a", "coordinates": [float(s[0]) + 0.3, float(s[1])], "arrive": "lift", "dwell": 0.5}]})
    outcome = plan_mission(mission, CONFIG).outcomes[0]
    assert not outcome.reached and "task.yaw follow is not supported" in outcome.reason


# One lift from the pipe to the tank in the next room: the partition reaches the roof, its doorway is off to the
# north (config/scenarios/tank_room.yaml).
PIPE_TO_TANK = {
    "scenario": "tank_room",
    "start": {"surface": "pipe", "coordinates": [0.3, -0.4]},
    "targets": [{"name": "tank_1", "surface": "tank", "coordinates": [0.4, 0.5], "dwell": 0.5}],
}
# the iterations, not the wall clock, bound the searches: the same flight on a loaded machine (about 2 s of it here)
CONFIG = PlannerConfig(seed=0, time_limit=600.0)


@pytest.mark.slow
def test_a_flight_no_fixed_detour_clears_is_planned_by_the_rrt_and_reexecutes(tmp_path):
    mission = parse_mission(copy.deepcopy(PIPE_TO_TANK))
    routes = Legs(mission.scenario, CONFIG, shortcut_attempts=10, flight="routes")
    result = plan_mission(mission, CONFIG, legs=routes)
    outcome = result.outcomes[0]
    assert not outcome.reached and outcome.flight == "failed"
    assert "blocked on every route tried" in outcome.reason
    legs = Legs(mission.scenario, CONFIG, shortcut_attempts=10)
    result = plan_mission(mission, CONFIG, legs=legs)
    outcome = result.outcomes[0]
    assert result.complete, outcome.reason
    assert outcome.flight == "rrt" and outcome.flight_duration_s > 0      # rrt: the straight line was invalid
    segments = result.legs[0].segments
    assert [s.phase for s in segments][:1] == ["retract"] and "approach" in [s.phase for s in segments]
    for a, b in zip(segments[:-1], segments[1:]):            # one continuous motion
        assert b.motion.t[0] == pytest.approx(a.motion.t[-1], abs=1e-9)
        assert np.array_equal(b.motion.q[0], a.motion.q[-1])
        assert a.motion.valid
    flight = [s for s in segments if s.phase == "flight"]
    assert flight and {s.surface for s in flight} == {FREE_FLIGHT}
    # nothing touched in flight: every robot shape at the margin from every obstacle, the pipe and the tank included
    checker = legs.surface(FREE_FLIGHT).loop.checker
    assert min(checker.clearance_at(q)[0] for s in flight for q in s.motion.q[::10]) >= checker.margin - 1e-9
    # through the doorway: the vehicle crosses the partition's plane at y 0.9 .. 2.2 m
    q = np.concatenate([s.motion.q for s in flight])
    crossing = q[np.flatnonzero(np.diff(np.sign(q[:, 0] - 1.6)) != 0)]
    assert crossing.size and np.all((crossing[:, 1] > 0.9) & (crossing[:, 1] < 2.2))
    path = write_mission(tmp_path, result, mission, CONFIG)
    replayed = reexecute(mission, read_legs(path), Legs(mission.scenario, CONFIG))
    assert replayed["valid"], replayed["violation"]
    assert replayed["max_tip_deviation_m"] < 1e-6
