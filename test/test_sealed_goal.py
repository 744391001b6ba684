"""Sealed goals (core/planning/sealed.py): a goal walled off from the start for the tip is refused before the search
with a reason naming the obstacles; a passage the tip fits through is never declared sealed; the grid marks a cell
blocked only where every point of it is within rho of an obstacle."""
import coal
import numpy as np
import pytest
import yaml

from aerial_cap_planner.core.config import package_config_dir
from aerial_cap_planner.core.mission.file import parse_mission
from aerial_cap_planner.core.mission.runner import plan_mission
from aerial_cap_planner.core.planning import sealed
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.planning.search_space import SearchSpace
from aerial_cap_planner.core.scene.collision import tip_obstruction
from aerial_cap_planner.core.scene.scenario import load_scenario, parse_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop

SCENARIOS = package_config_dir() / "scenarios"
SHIPPED = sorted(p.stem for p in SCENARIOS.glob("*.yaml"))
SEALED_SHIPPED = {"fenced_floor"}            # written to be sealed (docs/scenarios.md)
FENCE = ("fence_west", "fence_east", "fence_north", "fence_south")


def fenced(gap: float | None = None) -> dict:
    """fenced_floor, with a gap of `gap` m in the middle of its west panel (None: closed)."""
    data = yaml.safe_load((SCENARIOS / "fenced_floor.yaml").read_text())
    if gap is None:
        return data
    obstacles = [o for o in data["obstacles"] if o["name"] != "fence_west"]
    length = (2.2 - gap) / 2
    for name, sign in (("fence_west_north", 1.0), ("fence_west_south", -1.0)):
        obstacles.append({"name": name, "type": "box", "size": [0.1, length, 1.2],
                          "position": [0.95, sign * (gap / 2 + length / 2), 0.6]})
    data["obstacles"] = obstacles
    return data


def verdict(loop: ClosedLoop, goal=None, start_tip=None):
    """The sealed test for the scenario's start and goal (or the ones given), as the planner runs it."""
    scenario = loop.scenario
    space = SearchSpace.of(scenario)
    v_max = np.array([lim.v_max for lim in space.limits[:2]])
    start = space.surface_coordinates(scenario.start_tip if start_tip is None else np.asarray(start_tip))
    goal_s = space.surface_coordinates(scenario.goal if goal is None else np.asarray(goal))
    return sealed.sealed_goal(loop, space.lower[:2], space.upper[:2], v_max, start, goal_s, 0.02)


@pytest.fixture(scope="module")
def fenced_loop():
    return ClosedLoop.build(parse_scenario(fenced()))


def test_a_fenced_off_goal_is_refused_before_the_search_naming_the_fence(fenced_loop):
    config = PlannerConfig(seed=0)
    planner = ControlAwarePlanner(fenced_loop, config)
    planner.warm_up(fenced_loop.start_state())
    plan = planner.solve(fenced_loop.start_state(), fenced_loop.scenario.goal)
    assert not plan.success
    reason = plan.failure_reason
    assert reason.startswith("the goal is sealed off on surface 'floor': no free path for the tip"), reason
    assert all(repr(name) in reason for name in FENCE) and "crate" not in reason and "enclose the goal" in reason
    assert plan.stats.iterations == 0 and plan.tree_vertices is None      # refused like a bad goal: INVALID_GOAL
    assert plan.stats.planning_time_s < 0.05 * config.time_limit


def test_with_the_check_off_the_same_goal_is_searched(fenced_loop):
    plan = ControlAwarePlanner(fenced_loop, PlannerConfig(seed=0, max_iterations=20, sealed_check="off")).solve(
        fenced_loop.start_state(), fenced_loop.scenario.goal)
    assert not plan.success and plan.stats.iterations == 20
    assert "sealed" not in plan.failure_reason and "no valid path within the budget" in plan.failure_reason


def test_the_ablation_names_its_benchmark_files_and_table():
    from aerial_cap_planner.commands.benchmark import _switches, _variant
    assert _variant(PlannerConfig(sealed_check="off")) == "_sealed_check_off"
    assert _switches(PlannerConfig(sealed_check="off")).endswith(", sealed check off")
    assert "sealed" not in _switches(PlannerConfig()) + _variant(PlannerConfig())


def test_a_start_fenced_in_is_reported_as_enclosed(fenced_loop):
    inside, outside = [2.2, 0.5, 0.0], [-2.5, 0.0, 0.0]
    found = verdict(fenced_loop, goal=outside, start_tip=inside)
    assert found is not None and found.enclosed == "start" and set(found.obstacles) == set(FENCE)
    assert not found.region_edge


@pytest.mark.parametrize("gap", [0.14, 0.10])
def test_a_gap_the_tip_fits_through_is_not_sealed(gap):
    """0.14 m: the tip sphere (0.03 m) with its 0.05 m margin on both sides fits; 0.10 m: it does not, but a gap
    wider than 2 rho is never declared sealed (the test is conservative)."""
    loop = ClosedLoop.build(parse_scenario(fenced(gap)))
    assert verdict(loop) is None


def test_a_gap_narrower_than_the_tip_seals_the_goal():
    loop = ClosedLoop.build(parse_scenario(fenced(0.03)))
    found = verdict(loop)
    assert found is not None and {"fence_west_north", "fence_west_south"} <= set(found.obstacles)


def test_through_a_gap_the_robot_fits_through_the_goal_is_planned():
    """0.9 m: the vehicle (0.72 m across) with its 0.05 m margin on both sides fits, with 4 cm to spare."""
    loop = ClosedLoop.build(parse_scenario(fenced(0.9)))
    planner = ControlAwarePlanner(loop, PlannerConfig(seed=0, time_limit=60.0))
    planner.warm_up(loop.start_state())
    plan = planner.solve(loop.start_state(), loop.scenario.goal)
    assert plan.success, plan.failure_reason
    assert plan.stats.min_clearance_m >= loop.scenario.clearance


@pytest.mark.parametrize("name", SHIPPED)
def test_no_shipped_goal_is_sealed_but_the_fenced_one(name):
    found = verdict(ClosedLoop.build(load_scenario(name)))
    assert (found is not None) == (name in SEALED_SHIPPED), found and found.reason()


@pytest.mark.parametrize("name", ["fenced_floor", "cluttered", "pipe_mesh_valve", "inside_corner", "storage_tank",
                                  "tilted_pipe", "vertical_wall"])
def test_every_point_of_a_blocked_cell_is_within_rho_of_an_obstacle(name):
    """The soundness of the grid: in sampled blocked cells, the corners, the centre and random points are all closer
    than rho to an obstacle (coal, the tip sphere grown to rho), on planes, cylinders, a corner and a mesh."""
    loop = ClosedLoop.build(load_scenario(name))
    space = SearchSpace.of(loop.scenario)
    v_max = np.array([lim.v_max for lim in space.limits[:2]])
    grid = sealed.seal_grid(loop, space.lower[:2], space.upper[:2], v_max)
    cells = np.argwhere(grid.blocked)
    assert len(cells) > 0
    rng = np.random.default_rng(0)
    cells = cells[rng.choice(len(cells), size=min(150, len(cells)), replace=False)]
    offsets = np.vstack([[[0, 0], [0, 1], [1, 0], [1, 1], [0.5, 0.5]], rng.uniform(0, 1, (4, 2))])
    margin = grid.radius - loop.scenario.tip_radius
    for c in cells:
        for u in offsets:
            tip = loop.scenario.tip_surface.point(grid.lower + (c + u) * grid.step)
            assert tip_obstruction(loop.scenario, tip, margin) is not None, (c, u)


def test_a_whole_turn_of_a_pipe_joins_its_seam():
    """A ridge along the pipe's top from end to end separates the two sides unless the tip goes round the bottom,
    across the seam of the angle at -pi .. pi."""
    data = yaml.safe_load((SCENARIOS / "pipe.yaml").read_text())
    data["obstacles"] = [o for o in data["obstacles"] if o["name"] in ("floor", "pipe")]
    data["obstacles"].append({"name": "ridge", "type": "box", "size": [6.0, 0.04, 0.1], "position": [0.0, 0.0, 1.62]})
    data["task"]["region"] = {"min": [-1.5, -np.pi], "max": [1.5, np.pi]}
    data["task"]["workspace"] = {"min": [-1.6, -0.5, 0.9], "max": [1.6, 0.5, 1.9]}
    data["initial_state"]["tip"] = [-1.0, 0.1129, 1.5651]          # 0.6 rad either side of the top
    data["goal"] = [1.0, -0.1129, 1.5651]
    loop = ClosedLoop.build(parse_scenario(data))
    space = SearchSpace.of(loop.scenario)
    grid = sealed.seal_grid(loop, space.lower[:2], space.upper[:2], np.array([0.5, 1.5]))
    assert grid.wrap and grid.blocked[:, grid.cell_of([0.0, 0.0])[1]].all()     # the ridge cuts every row
    assert verdict(loop) is None
    data["task"]["region"] = {"min": [-1.5, -3.0], "max": [1.5, 3.0]}            # not a whole turn: sealed
    found = verdict(ClosedLoop.build(parse_scenario(data)))
    assert found is not None and found.obstacles == ("ridge",) and found.region_edge


@pytest.mark.parametrize("kind, size", [("box", (0.4, 0.2, 0.3)), ("cylinder", (0.2, 0.5)), ("sphere", (0.25,)),
                                        ("capsule", (0.1, 0.4))])
def test_signed_distances_are_coals(kind, size):
    shape = {"box": coal.Box, "cylinder": coal.Cylinder, "sphere": coal.Sphere, "capsule": coal.Capsule}[kind](*size)
    rng = np.random.default_rng(1)
    points = rng.uniform(-0.6, 0.6, (200, 3))
    mine = sealed._primitive(kind, points, np.tile((tuple(size) + (0.0, 0.0))[:3], (len(points), 1)))
    for p, d in zip(points, mine):
        request, result = coal.DistanceRequest(), coal.DistanceResult()
        theirs = coal.distance(coal.Sphere(1e-9), coal.Transform3s(np.eye(3), p), shape, coal.Transform3s(),
                               request, result)
        if d > 1e-6:
            assert d == pytest.approx(theirs, abs=1e-6)
        else:
            assert theirs <= 1e-6          # inside: coal reports contact


def test_a_mission_reports_a_sealed_target_with_its_reason_and_goes_on():
    mission = parse_mission({
        "scenario": "fenced_floor", "on_failure": "continue",
        "targets": [
            {"name": "west", "surface": "floor", "point": [-1.9, -0.6, 0.0]},
            {"name": "in_the_pen", "surface": "floor", "point": [2.2, 0.0, 0.0], "dwell": 0.5},
            {"name": "south", "surface": "floor", "point": [-1.2, -1.2, 0.0]},
        ]})
    config = PlannerConfig(seed=1)
    result = plan_mission(mission, config)
    assert [o.reached for o in result.outcomes] == [True, False, True], [o.reason for o in result.outcomes]
    failed = result.outcomes[1]
    assert failed.reason.startswith("slide on 'floor': the goal is sealed off on surface 'floor'"), failed.reason
    assert all(repr(name) in failed.reason for name in FENCE)
    assert failed.planning_time_s < 0.05 * config.time_limit


def test_a_point_cloud_fence_seals_and_its_blocked_cells_touch_it():
    """A square fence of 5 cm voxels (a live scene's point cloud, kind octree): the inside is a region of its own,
    and every sampled point of a blocked cell is within rho of the OcTree coal builds from the cloud."""
    import pinocchio as pin

    from aerial_cap_planner.core.scene.collision import Obstacle
    from aerial_cap_planner.core.scene.point_cloud import VoxelCloud
    from aerial_cap_planner.core.scene.surfaces import PlaneSurface
    res, rho = 0.05, 0.0465
    side = np.arange(-1.0, 1.0 + 1e-9, res)
    points = [p for z in np.arange(0.025, 0.5, res) for x in side
              for p in ((x, -1.0, z), (x, 1.0, z), (-1.0, x, z), (1.0, x, z))]
    cloud = Obstacle("cloud", "octree", pin.SE3.Identity(), voxels=VoxelCloud(np.array(points), res))
    surface = PlaneSurface(np.array([0.0, 0.0, 1.0]), 0.015)
    grid = sealed.build_seal_grid(surface, [cloud], np.array([-2.0, -2.0]), np.array([2.0, 2.0]), np.ones(2), rho,
                                  False)
    inside, outside = grid.labels[grid.cell_of([0.0, 0.0])], grid.labels[grid.cell_of([-1.8, -1.8])]
    assert inside and outside and inside != outside
    assert sealed._boundary(grid, {int(inside)}) == (("cloud",), False)
    tree, sphere = cloud.geometry(), coal.Sphere(rho)
    rng = np.random.default_rng(2)
    cells = np.argwhere(grid.blocked)
    for c in cells[rng.choice(len(cells), size=100, replace=False)]:
        for u in ([0, 0], [1, 1], [0.5, 0.5], rng.uniform(0, 1, 2)):
            p = surface.point(grid.lower + (c + np.asarray(u)) * grid.step)
            request, result = coal.CollisionRequest(), coal.CollisionResult()
            assert coal.collide(sphere, coal.Transform3s(np.eye(3), p), tree, coal.Transform3s(), request, result)
