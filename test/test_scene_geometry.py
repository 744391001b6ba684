"""Scene geometry: the broad phase against the pairwise check, sphere / capsule / mesh obstacles, the
safety margin (`clearance` verdicts) and explicit plane axes."""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from aerial_cap_planner.core.config import ConfigError, package_config_dir
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.planning.task_space import hover_then_move
from aerial_cap_planner.core.scene.collision import CollisionChecker, Obstacle
from aerial_cap_planner.core.scene.scenario import load_scenario, parse_scenario
from aerial_cap_planner.core.scene.surfaces import PlaneSurface
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop

# coal's GJK / EPA solve to 1e-6 and start from the previous query's guess: two checkers with different query
# histories agree on a distance to that tolerance, not bit for bit.
GJK_TOLERANCE = 1e-5
FLOOR_LIMITS = {"velocity": [0.6, 0.6], "acceleration": [1.0, 1.0], "jerk": [4.0, 4.0], "snap": [20.0, 20.0]}


def floor_scene(obstacles: list[dict], clearance: float = 0.0, start=(-1.0, 0.0, 0.0)) -> dict:
    """A floor inspected over a 4 m x 3 m patch, the given obstacles on it."""
    return {
        "name": "test_floor",
        "obstacles": [{"name": "floor", "type": "plane", "normal": [0, 0, 1], "offset": 0.0, "inspection": True},
                      *obstacles],
        "task": {"clearance": clearance, "region": {"min": [-2.0, -1.5], "max": [2.0, 1.5]},
                 "workspace": {"min": [-2.1, -1.6, -0.05], "max": [2.1, 1.6, 0.1]}, "limits": FLOOR_LIMITS},
        "initial_state": {"tip": list(start)},
    }


def random_configurations(robot, rng, n, lower, upper):
    """Vehicle anywhere in the box, tilted up to 0.3 rad, any yaw, arm anywhere in its limits."""
    qs = []
    for _ in range(n):
        rpy = [rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-np.pi, np.pi)]
        joints = rng.uniform(robot.arm.lower, robot.arm.upper)
        qs.append(robot.configuration(rng.uniform(lower, upper), rpy, joints=joints))
    return qs


def distant_boxes(rng, n, centre=(30.0, 0.0, 5.0), half=10.0) -> tuple[Obstacle, ...]:
    return tuple(Obstacle(f"far_{i}", "box", pin.SE3(np.eye(3), rng.uniform(np.subtract(centre, half),
                                                                            np.add(centre, half))),
                          size=tuple(rng.uniform(0.1, 0.5, 3))) for i in range(n))


def clutter(rng, n, lower, upper) -> tuple[Obstacle, ...]:
    """Small spheres, capsules and tilted boxes among the scene's own obstacles."""
    shapes = []
    for i in range(n):
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3)), rng.uniform(lower, upper))
        kind = ("sphere", "capsule", "box")[i % 3]
        size = {"sphere": (rng.uniform(0.05, 0.2),), "capsule": (rng.uniform(0.03, 0.1), rng.uniform(0.1, 0.6)),
                "box": tuple(rng.uniform(0.05, 0.4, 3))}[kind]
        shapes.append(Obstacle(f"clutter_{i}", kind, placement, size=size))
    return tuple(shapes)


@pytest.mark.parametrize("name, clearance", [("cluttered", 0.05), ("pipe", 0.0), ("pipe_mesh_valve", 0.05)])
def test_broad_phase_gives_the_pairwise_verdicts_and_distances(name, clearance):
    """Random configurations (jumps across the scene and 2 cm random walks, which reuse the broad phase's cached
    neighbourhood): the same verdict, pair and distance as checking every pair, with 300 distant boxes and small
    clutter added."""
    scenario = load_scenario(name)
    rng = np.random.default_rng(7)
    lower = scenario.limits.workspace_min - [0.5, 0.5, 0.0]
    upper = scenario.limits.workspace_max + [0.5, 0.5, 1.5]
    obstacles = scenario.obstacles + clutter(rng, 30, lower, upper) + distant_boxes(rng, 300)
    broad = CollisionChecker(scenario.robot, obstacles, clearance=clearance)
    pairwise = CollisionChecker(scenario.robot, obstacles, clearance=clearance, broad_phase=False)
    configurations = random_configurations(scenario.robot, rng, 150, lower, upper)
    walk = [configurations[0].copy()]
    for _ in range(150):
        q = walk[-1].copy()
        q[:3] += rng.normal(0.0, 0.02, 3)
        q[7:] = np.clip(q[7:] + rng.normal(0.0, 0.03, 2), scenario.robot.arm.lower, scenario.robot.arm.upper)
        walk.append(q)
    kinds = set()
    for q in configurations + walk:
        got, want = broad.check(q), pairwise.check(q)
        assert (got is None) == (want is None), (got, want)
        if want is not None:
            kinds.add(want.kind)
            assert (got.kind, got.pair) == (want.kind, want.pair)
            assert got.distance == pytest.approx(want.distance, abs=GJK_TOLERANCE)
        assert broad.first_collision(q) == pairwise.first_collision(q)
        d_broad, pair_broad = broad.clearance_at(q)
        d_pairwise, pair_pairwise = pairwise.clearance_at(q)
        assert d_broad == pytest.approx(d_pairwise, abs=GJK_TOLERANCE)
        assert pair_broad == pair_pairwise
    assert "collision" in kinds and (clearance == 0 or "clearance" in kinds)   # both verdicts were exercised


def test_distant_obstacles_are_not_narrow_phase_checked(scenarios, start_states):
    """Obstacles far outside the room never reach the narrow phase: the checked model is the same."""
    scenario = scenarios["cluttered"]
    rng = np.random.default_rng(3)
    plain = CollisionChecker(scenario.robot, scenario.obstacles, clearance=0.05)
    crowded = CollisionChecker(scenario.robot, scenario.obstacles + distant_boxes(rng, 1000), clearance=0.05)
    q = start_states["cluttered"].q
    assert plain.check(q) is None and crowded.check(q) is None
    assert crowded._local_model(q).pairs == plain._local_model(q).pairs


def test_huge_obstacles_skip_the_grid_and_are_checked_every_time(scenarios, start_states):
    """A 2 km slab under the floor spans millions of grid cells: it is checked at every call instead."""
    scenario = scenarios["cluttered"]
    slab = Obstacle("slab", "box", pin.SE3(np.eye(3), np.array([0.0, 0.0, -1.0])), size=(2000.0, 2000.0, 1.0))
    checker = CollisionChecker(scenario.robot, scenario.obstacles + (slab,), clearance=0.05)
    assert len(scenario.obstacles) in checker._always
    pairwise = CollisionChecker(scenario.robot, scenario.obstacles + (slab,), clearance=0.05, broad_phase=False)
    q = start_states["cluttered"].q.copy()
    assert checker.check(q) is None
    q[2] -= 1.0                                               # the vehicle through the floor into the slab
    assert checker.first_collision(q) == pairwise.first_collision(q) == ("body", "floor")
    assert ("body", "slab") in checker._local_model(q).pairs
    assert checker.clearance_at(q)[0] == pytest.approx(pairwise.clearance_at(q)[0], abs=GJK_TOLERANCE)


def move(loop, delta, duration=3.0):
    start = loop.rest_state(loop.scenario.start_tip)
    x0 = loop.search_point(loop.scenario.start_tip)
    return start, hover_then_move(loop.task_space, x0, x0 + np.asarray(delta, dtype=float), 0.2, duration, settle=0.3)


def run_past(obstacle: dict, clearance: float = 0.0):
    """The tip slides 2 m along x on the floor from (-1, 0, 0); the result of that motion with `obstacle`."""
    loop = ClosedLoop.build(parse_scenario(floor_scene([obstacle], clearance)))
    start, reference = move(loop, [2.0, 0.0])
    return loop.simulator.run(start, reference)


def write_unit_cube_stl(path: Path) -> Path:
    """An ASCII STL of the cube [-0.5, 0.5]^3 (12 triangles, outward normals)."""
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    lines = ["solid cube"]
    for a, b, c, d in faces:
        for tri in ((a, b, c), (a, c, d)):
            p = corners[list(tri)]
            n = np.cross(p[1] - p[0], p[2] - p[0])
            lines += [f"facet normal {n[0]} {n[1]} {n[2]}", "outer loop",
                      *[f"vertex {v[0]} {v[1]} {v[2]}" for v in p], "endloop", "endfacet"]
    path.write_text("\n".join(lines + ["endsolid cube"]) + "\n")
    return path


@pytest.mark.parametrize("y", [0.0, 1.2])
def test_a_mesh_blocks_the_motion_a_box_of_the_same_shape_blocks(tmp_path, y):
    """A unit-cube STL scaled to 0.3 x 0.3 x 1.0 m in the tip's way stops the motion where the box does (same
    pair, same instant); moved aside, neither does."""
    cube = write_unit_cube_stl(tmp_path / "cube.stl")
    pose = {"position": [0.0, y, 0.5], "rpy": [0.0, 0.0, 0.3]}
    box = run_past({"name": "block", "type": "box", "size": [0.3, 0.3, 1.0], **pose})
    mesh = run_past({"name": "block", "type": "mesh", "file": str(cube), "scale": [0.3, 0.3, 1.0], **pose})
    if y == 0.0:
        assert box.violation is not None and box.violation.kind == "collision", box.violation
        assert mesh.violation is not None and mesh.violation.kind == "collision", mesh.violation
        assert mesh.violation.detail == box.violation.detail
        assert mesh.violation.time == pytest.approx(box.violation.time, abs=1e-9)
    else:
        assert box.violation is None and mesh.violation is None, (box.violation, mesh.violation)


@pytest.mark.parametrize("shape", [
    {"type": "sphere", "radius": 0.25, "position": [0.0, 0.0, 0.5]},
    {"type": "capsule", "radius": 0.1, "length": 0.8, "position": [0.0, 0.0, 0.6], "rpy": [1.5707963, 0.0, 0.0]},
])
def test_spheres_and_capsules_block_the_motion(shape):
    blocked = run_past({"name": "thing", **shape})
    assert blocked.violation is not None and blocked.violation.kind == "collision", blocked.violation
    assert "thing" in blocked.violation.detail
    aside = copy.deepcopy(shape)
    aside["position"][1] = 1.2
    assert run_past({"name": "thing", **aside}).violation is None


def test_a_motion_3cm_from_a_wall_violates_a_5cm_clearance_not_a_2cm_one(robot):
    """The vehicle body (radius 0.36 m) drifts from 10 cm to 3 cm off a wall running along x."""
    rest = ClosedLoop.build(parse_scenario(floor_scene([]))).rest_state([-1.0, 0.0, 0.0])
    body_y = rest.q[1]
    wall = {"name": "wall", "type": "box", "size": [4.0, 0.2, 2.0], "position": [0.0, body_y + 0.36 + 0.10 + 0.1, 1.0]}
    results = {}
    for clearance in (0.05, 0.02):
        loop = ClosedLoop.build(parse_scenario(floor_scene([wall], clearance)))
        start, reference = move(loop, [1.5, 0.07])
        results[clearance] = loop.simulator.run(start, reference)
    violation = results[0.05].violation
    assert violation is not None and violation.kind == "clearance", violation
    assert "body" in violation.detail and "wall" in violation.detail
    assert 0.04 < violation.value < 0.05 and violation.limit == pytest.approx(0.05)
    assert results[0.02].violation is None, results[0.02].violation
    final_gap = CollisionChecker(robot, loop.scenario.obstacles).clearance_at(results[0.02].final.q)[0]
    assert 0.025 < final_gap < 0.035


def test_clearance_is_read_from_the_scenario_and_defaults_to_5cm():
    data = floor_scene([])
    assert parse_scenario(data).clearance == 0.0
    del data["task"]["clearance"]
    assert parse_scenario(data).clearance == pytest.approx(0.05)
    data["task"]["clearance"] = -0.01
    with pytest.raises(ConfigError, match="task.clearance"):
        parse_scenario(data)


def test_shipped_mesh_scene_loads_its_stl():
    scenario = load_scenario("pipe_mesh_valve")
    valve = scenario.obstacle("valve")
    assert valve.kind == "mesh" and valve.mesh.source.name == "valve_actuator.stl"
    assert 200 <= len(valve.mesh.triangles) <= 1000
    top = valve.placement.translation[2] + valve.mesh.vertices[:, 2].max()
    assert top == pytest.approx(1.885)


@pytest.mark.parametrize("change, key, message", [
    ({"file": "missing.stl"}, "obstacles[1].file", "missing.stl"),
    ({"file": "valve.ply"}, "obstacles[1].file", "STL, OBJ or DAE"),
    ({"scale": [1.0, -1.0, 1.0]}, "obstacles[1].scale", "> 0"),
    ({"scale": [1.0, 1.0]}, "obstacles[1].scale", "3 numbers"),
])
def test_malformed_mesh_obstacles_name_the_key(tmp_path, change, key, message):
    write_unit_cube_stl(tmp_path / "cube.stl")
    data = floor_scene([{"name": "m", "type": "mesh", "file": "cube.stl", "position": [0, 0, 1], **change}])
    with pytest.raises(ConfigError) as info:
        parse_scenario(data, tmp_path / "scene.yaml")
    assert info.value.key == key and message in str(info.value), str(info.value)


def test_mesh_file_is_relative_to_the_scenario_file(tmp_path):
    (tmp_path / "meshes").mkdir()
    write_unit_cube_stl(tmp_path / "meshes" / "cube.stl")
    data = floor_scene([{"name": "m", "type": "mesh", "file": "meshes/cube.stl", "scale": [2, 2, 2],
                         "position": [0, 0, 1]}])
    mesh = parse_scenario(data, tmp_path / "scene.yaml").obstacle("m").mesh
    assert np.allclose(np.abs(mesh.vertices), 1.0)


# ---------------------------------------------------------------------- plane axes
def wall_yaml() -> dict:
    return yaml.safe_load((Path(__file__).parent / "data" / "wall_axes.yaml").read_text())


@pytest.mark.parametrize("surface", [
    PlaneSurface(np.array([-1.0, 0.0, 0.0]), -1.0, axes=(np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]))),
    PlaneSurface(np.array([-1.0, 0.0, 0.0]), -1.0),
    PlaneSurface(np.array([0.0, 0.6, 0.8]), 0.3),
    PlaneSurface(np.array([0.0, 0.0, 1.0]), 0.0),
])
def test_plane_coordinates_round_trip(surface):
    rng = np.random.default_rng(0)
    s = rng.uniform(-2.0, 2.0, (50, 2))
    p = surface.point(s)
    assert np.allclose(surface.signed_distance(p), 0.0, atol=1e-12)
    assert np.allclose(surface.coordinates(p), s, atol=1e-12)
    e1, e2 = surface.basis
    assert np.allclose([e1 @ e1, e2 @ e2, e1 @ e2, e1 @ surface.normal, e2 @ surface.normal], [1, 1, 0, 0, 0])


def test_plane_default_axes_follow_the_documented_rule():
    floor = PlaneSurface(np.array([0.0, 0.0, 1.0]), 0.0)
    assert np.allclose(floor.basis, [[1, 0, 0], [0, 1, 0]])          # world x, y
    wall = PlaneSurface(np.array([-1.0, 0.0, 0.0]), -1.0)
    assert np.allclose(wall.basis, [[0, 0, 1], [0, 1, 0]])           # up, then n x up


def test_explicit_axes_are_the_scenario_coordinates():
    scenario = parse_scenario(wall_yaml())
    e1, e2 = scenario.surface.basis
    assert np.allclose(e1, [0, 1, 0]) and np.allclose(e2, [0, 0, 1])
    assert np.allclose(scenario.tip_surface.coordinates(scenario.start_tip), [-0.5, 1.2])


@pytest.mark.parametrize("axes, key, message", [
    ([[0, 1, 0], [0, 0, 2]], "obstacles[1].axes[1]", "unit"),
    ([[0, 1, 0], [1, 0, 0]], "obstacles[1].axes[1]", "in the plane"),
    ([[0, 1, 0], [0, 0.6, 0.8]], "obstacles[1].axes", "orthogonal"),
    ([[0, 1, 0]], "obstacles[1].axes", "two 3-vectors"),
])
def test_bad_plane_axes_are_rejected_naming_the_key(axes, key, message):
    data = wall_yaml()
    data["obstacles"][1]["axes"] = axes
    with pytest.raises(ConfigError) as info:
        parse_scenario(data)
    assert info.value.key == key and message in str(info.value), str(info.value)


def test_a_region_missing_the_start_is_rejected_naming_the_basis():
    data = wall_yaml()
    data["task"]["region"] = {"min": [0.0, 0.6], "max": [1.0, 1.8]}     # the start is at s1 = -0.5
    with pytest.raises(ConfigError) as info:
        parse_scenario(data)
    text = str(info.value)
    assert info.value.key == "task.region" and "initial_state.tip" in text
    assert "s1 along [0, 1, 0], s2 along [0, 0, 1]" in text, text


def test_a_vertical_wall_with_explicit_axes_plans():
    scenario = parse_scenario(wall_yaml())
    loop = ClosedLoop.build(scenario)
    plan = ControlAwarePlanner(loop, PlannerConfig(time_limit=120.0, seed=0)).solve(loop.start_state(), scenario.goal)
    assert plan.success, plan.failure_reason
    assert np.linalg.norm(plan.motion.tip[-1] - scenario.tip_surface.point(
        scenario.tip_surface.coordinates(scenario.goal))) < 0.05
    assert plan.stats.min_clearance_m >= scenario.clearance
    assert plan.stats.clearance_m == scenario.clearance


def test_shipped_scenarios_keep_their_inspection_coordinates():
    """The documented default rule is what the shipped scenes were written in."""
    for name in ("cluttered", "low_passage", "u_trap"):
        assert np.allclose(load_scenario(name).surface.basis, [[1, 0, 0], [0, 1, 0]])
    assert (package_config_dir() / "meshes" / "valve_actuator.stl").is_file()


# ---------------------------------------------------------------------- drawing
def shapes_scene(tmp_path):
    write_unit_cube_stl(tmp_path / "cube.stl")
    return parse_scenario(floor_scene([
        {"name": "ball", "type": "sphere", "radius": 0.2, "position": [0.5, 0.5, 0.5]},
        {"name": "rod", "type": "capsule", "radius": 0.05, "length": 0.6, "position": [-0.5, 0.5, 0.5]},
        {"name": "block", "type": "mesh", "file": "cube.stl", "scale": [0.3, 0.3, 1.0], "position": [0.0, -0.8, 0.5]},
    ]), tmp_path / "scene.yaml")


def test_scene_markers_for_spheres_capsules_and_meshes(tmp_path):
    from visualization_msgs.msg import Marker

    from aerial_cap_planner.ros.conversions import scene_markers
    scenario = shapes_scene(tmp_path)
    markers = {m.text: m for m in scene_markers(scenario).markers}
    assert markers["ball"].type == Marker.SPHERE and markers["ball"].scale.x == pytest.approx(0.4)
    for name in ("rod", "block"):
        assert markers[name].type == Marker.TRIANGLE_LIST
        vertices, triangles = scenario.obstacle(name).surface_triangles()
        assert len(markers[name].points) == 3 * len(triangles)
    block = np.array([[p.x, p.y, p.z] for p in markers["block"].points])
    assert np.allclose(np.abs(block), [0.15, 0.15, 0.5])           # the scaled cube, in the obstacle's frame
    rod = np.array([[p.x, p.y, p.z] for p in markers["rod"].points])
    assert np.abs(rod[:, 2]).max() == pytest.approx(0.35) and np.hypot(rod[:, 0], rod[:, 1]).max() <= 0.05 + 1e-12
    assert len({m.id for m in markers.values()}) == len(markers)


def test_figures_draw_spheres_capsules_and_meshes_cut_to_the_view(tmp_path):
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    from aerial_cap_planner.plots import draw_scene
    scenario = shapes_scene(tmp_path)
    fig = plt.figure()
    ax = fig.add_subplot(111, projection="3d")
    view = (np.array([-2.0, -2.0, 0.0]), np.array([2.0, 0.0, 2.0]))    # the ball and the rod are cut away
    draw_scene(ax, scenario, view=view)
    collections = [c for c in ax.collections if isinstance(c, Line3DCollection)]
    assert len(collections) == 1
    points = np.concatenate([np.asarray(s) for s in collections[0]._segments3d])
    assert points[:, 1].max() <= 0.0 + 1e-12 and points[:, 1].min() == pytest.approx(-0.95)
    plt.close(fig)


def test_the_obstacle_grid_finds_exactly_the_boxes_within_the_radius():
    """ObstacleGrid.near against the brute force on random boxes and query points, including points on cell
    borders and repeated queries from the same cell (its per-cell candidate lists are cached)."""
    from aerial_cap_planner.core.scene.collision import ObstacleGrid
    rng = np.random.default_rng(3)
    centres = rng.uniform(-5.0, 5.0, (300, 3))
    half = rng.uniform(0.02, 0.6, (300, 3))
    lower, upper = centres - half, centres + half
    grid = ObstacleGrid(lower, upper, 0.4)
    points = np.concatenate([rng.uniform(-6.0, 6.0, (400, 3)), np.round(rng.uniform(-6.0, 6.0, (100, 3)) / 0.4) * 0.4])
    for radius in (0.3, 0.4, 1.1):
        for point in np.concatenate([points, points[:50] + 1e-3]):
            gap = np.maximum(np.maximum(lower - point, point - upper), 0.0)
            expected = tuple(np.flatnonzero(np.einsum("ij,ij->i", gap, gap) <= radius * radius).tolist())
            assert grid.near(point, radius) == expected
