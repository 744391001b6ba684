"""Inspection missions (core/mission): planning tours over several surfaces of inspection_plant, re-executing them
from their files, failing targets with a reason, and refusing bad mission files naming the key."""
import copy

import numpy as np
import pytest

from aerial_cap_planner.core.config import ConfigError, package_config_dir
from aerial_cap_planner.core.mission.file import load_mission, parse_mission
from aerial_cap_planner.core.mission.flight import FREE_FLIGHT
from aerial_cap_planner.core.mission.legs import (
    DWELL_TOLERANCE,
    JOINT_DWELL_TOLERANCE,
    RETRACT_DISTANCE,
    ROBOT_DWELL_TOLERANCE,
    Legs,
)
from aerial_cap_planner.core.mission.record import read_legs, reexecute, write_mission
from aerial_cap_planner.core.mission.runner import plan_mission
from aerial_cap_planner.core.plan.file_format import read_trajectory
from aerial_cap_planner.core.planning.planner import PlannerConfig

CONFIG = PlannerConfig(seed=1)
CONTACT_PHASES = ("contact", "settle", "dwell")
# Two targets on the low pipe (slide between them), one on the tank (a flight between surfaces).
TWO_SURFACES = {
    "scenario": "inspection_plant",
    "targets": [
        {"name": "pipe_a", "surface": "low_pipe", "coordinates": [0.4, 0.0], "dwell": 0.5},
        {"name": "pipe_b", "surface": "low_pipe", "coordinates": [0.0, -0.3], "dwell": 0.5},
        {"name": "tank_top", "surface": "tank", "coordinates": [0.0, 0.3], "dwell": 1.0},
    ],
}


def _tip_off_surface(legs: Legs, surface: str, tip: np.ndarray) -> np.ndarray:
    """Signed distance of the tip centre from the surface offset by the tip radius (0 in contact)."""
    return legs.surface(surface).scenario.tip_surface.signed_distance(tip)


@pytest.fixture(scope="module")
def legs():
    return Legs(parse_mission(copy.deepcopy(TWO_SURFACES)).scenario, CONFIG)


@pytest.fixture(scope="module")
def two_surfaces(legs, tmp_path_factory):
    mission = parse_mission(copy.deepcopy(TWO_SURFACES))
    seen = []
    result = plan_mission(mission, CONFIG, legs=legs, on_leg=lambda leg, outcome: seen.append(outcome.name))
    out = tmp_path_factory.mktemp("mission")
    return mission, result, write_mission(out, result, mission, CONFIG), seen


def test_a_two_surface_mission_plans_and_reexecutes_from_its_files(two_surfaces, legs):
    mission, result, path, seen = two_surfaces
    assert result.complete, [o.reason for o in result.outcomes]
    assert seen == ["pipe_a", "pipe_b", "tank_top"]           # each leg announced as soon as it was planned
    assert [o.arrive for o in result.outcomes] == ["slide", "slide", "lift"]
    assert result.first_leg_ready_s <= result.planning_time_s
    # one continuous motion: every segment starts at the instant and state the previous one ended
    segments = result.segments
    for a, b in zip(segments[:-1], segments[1:]):
        assert b.motion.t[0] == pytest.approx(a.motion.t[-1], abs=1e-9)
        assert np.array_equal(b.motion.q[0], a.motion.q[-1])
        assert a.motion.valid
    assert {s.surface for s in segments if s.phase == "flight"} == {FREE_FLIGHT}     # nothing may touch in flight
    assert {s.surface for s in segments if s.phase == "approach"} == {"tank"}
    leg_files = read_legs(path)
    assert [d["mission_leg"]["target"] for d in leg_files] == ["pipe_a", "pipe_b", "tank_top"]
    for leg in result.legs:                  # each leg in the plan format
        trajectory = read_trajectory(path.parent / f"legs/{result.order.index(leg.target) + 1:02d}_{leg.target}.json")
        assert trajectory.t[0] == pytest.approx(leg.segments[0].motion.t[0])
        assert trajectory.t[-1] == pytest.approx(leg.segments[-1].motion.t[-1])
    replayed = reexecute(mission, leg_files, legs)
    assert replayed["valid"], replayed["violation"]
    assert replayed["max_tip_deviation_m"] < 1e-6
    assert replayed["duration_s"] == pytest.approx(result.duration, abs=1e-9)


def test_contact_is_kept_while_sliding_and_the_dwell_holds_the_tip(two_surfaces, legs):
    _, result, _, _ = two_surfaces
    for segment in result.segments:
        if segment.phase in CONTACT_PHASES:
            off = _tip_off_surface(legs, segment.surface, segment.motion.tip)
            assert np.abs(off).max() < 1e-3, segment.phase
    for outcome, leg in zip(result.outcomes, result.legs):
        dwell = [s for s in leg.segments if s.phase == "dwell"]
        assert len(dwell) == 1 and dwell[0].duration == pytest.approx(outcome.dwell_s)
        target = parse_mission(copy.deepcopy(TWO_SURFACES)).target(outcome.name).point.tip
        error = np.linalg.norm(dwell[0].motion.tip - target, axis=1)
        assert error.max() < DWELL_TOLERANCE
        assert outcome.dwell_max_tip_error_m == pytest.approx(error.max())
        assert outcome.dwell_max_base_displacement_m < ROBOT_DWELL_TOLERANCE
        assert outcome.dwell_max_joint_change_rad < JOINT_DWELL_TOLERANCE
        assert outcome.time_in_contact_s >= outcome.dwell_s


def test_a_lift_between_two_targets_on_one_surface_leaves_and_retouches_it(legs):
    data = copy.deepcopy(TWO_SURFACES)
    data["targets"] = data["targets"][:2]
    data["targets"][1]["arrive"] = "lift"
    result = plan_mission(parse_mission(data), CONFIG, legs=legs)
    assert result.complete, [o.reason for o in result.outcomes]
    leg = result.legs[1]
    assert [s.phase for s in leg.segments][:3] == ["retract", "flight", "approach"]
    assert {s.surface for s in leg.segments} == {"low_pipe", FREE_FLIGHT}
    off = np.concatenate([_tip_off_surface(legs, "low_pipe", s.motion.tip) for s in leg.segments])
    assert off[0] == pytest.approx(0.0, abs=1e-3)
    assert off.max() > 0.9 * RETRACT_DISTANCE          # it left the surface ...
    assert abs(off[-1]) < 1e-3                          # ... and touches it again at the target
    assert np.linalg.norm(leg.segments[-1].motion.tip[-1] - parse_mission(data).target("pipe_b").point.tip) < 1e-3


UNDER_THE_TANK = {"name": "under_tank", "surface": "floor", "point": [2.1, 0.0, 0.0], "dwell": 0.5}


@pytest.mark.slow
@pytest.mark.parametrize("on_failure", ["continue", "stop"])
def test_an_unreachable_target_is_reported_with_its_reason(legs, on_failure):
    data = copy.deepcopy(TWO_SURFACES)
    data["on_failure"] = on_failure
    data["targets"] = [data["targets"][0], UNDER_THE_TANK, data["targets"][1]]
    result = plan_mission(parse_mission(data), CONFIG, legs=legs)
    failed = result.outcomes[1]
    assert failed.name == "under_tank" and not failed.reached
    assert "tank" in failed.reason                      # the body would touch the tank
    assert not result.complete
    if on_failure == "continue":
        assert [o.reached for o in result.outcomes] == [True, False, True]
        # the next leg starts where the last reached target left the robot
        assert np.array_equal(result.legs[1].start.q, result.legs[0].segments[-1].motion.final.q)
    else:
        assert [o.name for o in result.outcomes] == ["pipe_a", "under_tank"]
        assert "under_tank" in result.stopped


def _world_point(target: dict, point: list) -> None:
    """A target given by a world point instead of surface coordinates."""
    del target["coordinates"]
    target["point"] = point


def _bad(edit):
    data = copy.deepcopy(TWO_SURFACES)
    edit(data)
    return data


@pytest.mark.parametrize("edit, key, words", [
    (lambda d: d["targets"][1].update(surface="chimney"), "targets[1].surface", "unknown inspection surface"),
    (lambda d: _world_point(d["targets"][0], [0.0, 0.0, 1.6]), "targets[0].point", "off surface"),
    (lambda d: d["targets"][2].update(coordinates=[0.0, 2.0]), "targets[2].coordinates", "outside the region"),
    (lambda d: d["targets"][1].update(dwell=-1.0), "targets[1].dwell", ">= 0"),
    (lambda d: d["targets"][2].update(name="pipe_a"), "targets[2].name", "duplicate"),
    (lambda d: d.update(order="shortest"), "order", "shortest"),
    (lambda d: d["targets"][0].update(arrive="jump"), "targets[0].arrive", "jump"),
    (lambda d: d["targets"][0].update(dwel=1.0), "targets[0].dwel", "unknown key"),
    (lambda d: d.update(targets=[]), "targets", "at least one"),
])
def test_bad_mission_files_are_refused_naming_the_key(edit, key, words):
    with pytest.raises(ConfigError) as exc:
        parse_mission(_bad(edit))
    assert exc.value.key == key
    assert words in str(exc.value)


def test_every_leg_keeps_the_safety_margin(two_surfaces):
    mission, result, _, _ = two_surfaces
    for outcome in result.outcomes:
        assert outcome.min_clearance_m >= mission.scenario.clearance - 1e-9, outcome.min_clearance_pair
    assert result.statistics()["min_clearance_m"] == min(o.min_clearance_m for o in result.outcomes)


@pytest.mark.slow
def test_the_mission_command_writes_mission_json_the_legs_and_a_figure(tmp_path, capsys):
    import json

    import yaml

    from aerial_cap_planner.cli import main
    data = copy.deepcopy(TWO_SURFACES)
    data["targets"] = [data["targets"][0], UNDER_THE_TANK, data["targets"][2]]
    mission_file = tmp_path / "m.yaml"
    mission_file.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    status = main(["mission", "--mission-file", str(mission_file), "--out", str(out), "--seed", "1"])
    printed = capsys.readouterr().out
    assert status == 2                                  # not every target reached
    assert "[1/3] pipe_a on low_pipe: slide" in printed and "[2/3] under_tank on floor: NOT REACHED" in printed
    result = json.loads((out / "mission.json").read_text())
    assert result["order"] == ["pipe_a", "under_tank", "tank_top"]
    assert [o["reached"] for o in result["outcomes"]] == [True, False, True]
    assert result["outcomes"][1]["reason"]
    assert [leg["file"] for leg in result["legs"]] == ["legs/01_pipe_a.json", "legs/03_tank_top.json"]
    assert result["reexecution"]["valid"] and result["reexecution"]["max_tip_deviation_m"] < 1e-6
    phases = {s["phase"] for leg in result["legs"] for s in leg["segments"]}
    assert {"contact", "dwell", "retract", "flight", "approach"} <= phases
    for leg in result["legs"]:
        assert read_trajectory(out / leg["file"]).t[-1] == pytest.approx(leg["end_s"])
    assert (out / "mission.png").stat().st_size > 10_000


def test_the_mission_command_refuses_a_bad_file_naming_the_key(tmp_path, capsys):
    import yaml

    from aerial_cap_planner.cli import main
    mission_file = tmp_path / "m.yaml"
    mission_file.write_text(yaml.safe_dump(_bad(lambda d: d["targets"][1].update(dwell=-2))))
    with pytest.raises(SystemExit) as exc:
        main(["mission", "--mission-file", str(mission_file), "--out", str(tmp_path / "out")])
    assert exc.value.code == 2
    assert "targets[1].dwell" in capsys.readouterr().err


MISSIONS = package_config_dir() / "missions"


@pytest.mark.parametrize("name, targets, surfaces", [("inspection_plant", 12, 3), ("inspection_plant_large", 40, 5),
                                                     ("tank_room", 4, 2)])
def test_the_shipped_missions_parse(name, targets, surfaces):
    mission = load_mission(MISSIONS / f"{name}.yaml")
    assert len(mission.targets) >= targets
    assert len({t.surface for t in mission.targets}) >= surfaces
    assert mission.order == "given" and mission.on_failure == "continue"


def test_the_large_mission_is_what_its_generator_writes(tmp_path):
    import runpy
    generator = runpy.run_path(str(MISSIONS / "generate_large_mission.py"))
    scene, mission = tmp_path / "scenarios" / "large.yaml", tmp_path / "missions" / "large.yaml"
    generator["main"](["--seed", "0", "--targets", "40", "--scene", str(scene), "--mission", str(mission)])
    shipped_scene = package_config_dir() / "scenarios" / "inspection_plant_large.yaml"
    assert scene.read_text() == shipped_scene.read_text()
    written = mission.read_text().replace("../scenarios/large.yaml", "../scenarios/inspection_plant_large.yaml")
    assert written == (MISSIONS / "inspection_plant_large.yaml").read_text()


def test_the_open_tour_solver_finds_the_shortest_order_of_a_small_asymmetric_matrix():
    import itertools

    from aerial_cap_planner.core.mission.order import solve_open_tour, tour_cost
    rng = np.random.default_rng(3)
    n = 6
    cost = rng.uniform(1.0, 20.0, (n + 2, n + 2))
    cost[:, -1] = 0.0                       # an open tour: the end is free
    best = min(tour_cost(cost, list(p)) for p in itertools.permutations(range(1, n + 1)))
    tour = solve_open_tour(cost, time_limit=0.5)
    assert sorted(tour) == list(range(1, n + 1))
    assert tour_cost(cost, tour) == pytest.approx(best, abs=2e-3)      # the solver works in whole milliseconds


def test_the_lift_estimate_is_the_planned_lift(two_surfaces, legs):
    from aerial_cap_planner.core.mission.order import leg_estimate
    mission, result, _, _ = two_surfaces
    outcome = result.outcomes[2]
    assert outcome.arrive == "lift"
    estimate = leg_estimate(legs, mission.target("pipe_b").point, mission.target("tank_top"))
    assert estimate == pytest.approx(outcome.leg_duration_s - outcome.dwell_s, abs=0.3)


def test_order_optimize_groups_the_targets_of_a_surface_and_reports_both_costs(legs):
    data = copy.deepcopy(TWO_SURFACES)
    data["order"] = "optimize"
    data["targets"] = [data["targets"][0], data["targets"][2], data["targets"][1]]   # pipe, tank, pipe
    mission = parse_mission(data)
    announced = []
    result = plan_mission(mission, CONFIG, legs=legs, on_order=lambda names, o: announced.append(names))
    assert announced == [result.order]
    assert result.order == ["pipe_a", "pipe_b", "tank_top"]
    o = result.ordering
    assert o["estimated_cost_s"] < o["given_estimated_cost_s"]
    assert o["planned_cost_s"] == pytest.approx(result.duration)
    assert abs(o["planned_cost_s"] - o["estimated_cost_s"]) < 0.25 * o["planned_cost_s"]
    assert result.complete


def test_mission_bench_plans_each_order_mode_and_summarises(tmp_path):
    import json

    import yaml

    from aerial_cap_planner.cli import main
    data = copy.deepcopy(TWO_SURFACES)
    data["targets"] = [data["targets"][0], data["targets"][2], data["targets"][1]]
    mission_file = tmp_path / "m.yaml"
    mission_file.write_text(yaml.safe_dump(data))
    out = tmp_path / "bench.json"
    assert main(["mission-bench", "--mission-file", str(mission_file), "--seeds", "1", "--random-orders", "1",
                 "--shortcut", "0", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert [r["mode"] for r in result["runs"]] == ["given", "optimize", "random"]
    given, optimized = result["summary"]["given"], result["summary"]["optimize"]
    assert given["runs"] == optimized["runs"] == 1
    assert optimized["mission_duration_median_s"] == result["runs"][1]["mission_duration_s"]
    assert result["summary"]["optimize_over_given"] == pytest.approx(
        result["runs"][1]["mission_duration_s"] / result["runs"][0]["mission_duration_s"])
    assert result["runs"][1]["ordering"]["planned_cost_s"] == result["runs"][1]["mission_duration_s"]


def test_return_to_is_the_last_leg_of_an_optimized_tour(legs, tmp_path):
    from aerial_cap_planner.core.mission.record import read_legs, reexecute, write_mission
    data = copy.deepcopy(TWO_SURFACES)
    data["order"] = "optimize"
    data["targets"] = data["targets"][:2]
    data["return_to"] = {"surface": "low_pipe", "coordinates": [1.0, 0.0]}
    mission = parse_mission(data)
    result = plan_mission(mission, CONFIG, legs=legs)
    assert result.complete, [o.reason for o in result.outcomes]
    assert result.order[-1] == "return_to" and sorted(result.order[:-1]) == ["pipe_a", "pipe_b"]
    assert result.outcomes[-1].arrive == "lift" and result.outcomes[-1].dwell_s == 0.0
    tip = result.legs[-1].segments[-1].motion.tip[-1]
    assert np.linalg.norm(tip - mission.return_to.tip) < 1e-3
    path = write_mission(tmp_path, result, mission, CONFIG)
    assert reexecute(mission, read_legs(path), legs)["max_tip_deviation_m"] < 1e-6
