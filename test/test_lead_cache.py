"""The lead at scale (core/planning/lead_cache.py): grids built once per scene with the reference's verdicts, the
cached lead equal to a freshly computed one, the corridor A*, and the floor-inspection halls."""
import numpy as np
import pytest

from aerial_cap_planner.core.planning import lead_cache
from aerial_cap_planner.core.planning.guide import FlexibleRange, GuideConfig, compute_lead
from aerial_cap_planner.core.planning.lead_cache import compute_fast_lead, corridor_astar, scene_key, scene_lead
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner
from aerial_cap_planner.core.scene.halls import hall_columns, hall_scenario, load_hall
from aerial_cap_planner.core.scene.live_scene import LiveScene, Operation, Pose, Primitive, SceneObject, use_scene
from aerial_cap_planner.core.scene.scenario import load_scenario, parse_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop


@pytest.fixture(scope="module")
def hall():
    scenario = load_hall(40, 1)
    loop = ClosedLoop.build(scenario)
    planner = ControlAwarePlanner(loop)
    return scenario, loop, planner, loop.start_state()


def _ends(loop, planner, scenario, start):
    s0 = loop.task_space.coordinates(loop.plant_model.end_effector(loop.plant_model.create_data(), start.q).position)
    return np.asarray(s0)[:2], planner.goal_point(scenario.goal), planner.space.lower[:2], planner.space.upper[:2]


def test_the_halls_keep_their_gaps_and_density():
    for columns in (40, 400):
        centres, radii, hx, hy = hall_columns(columns, 3)
        assert abs(len(centres) - columns) <= 0.15 * columns
        gaps = np.linalg.norm(centres[:, None] - centres[None], axis=-1) - radii[:, None] - radii[None]
        np.fill_diagonal(gaps, np.inf)
        assert gaps.min() >= 0.95
        assert np.all(np.abs(centres[:, 0]) + radii < hx) and np.all(np.abs(centres[:, 1]) + radii < hy)
    assert hall_scenario(160, 2) == hall_scenario(160, 2)
    assert hall_scenario(160, 2) != hall_scenario(160, 3)


def test_the_batch_check_gives_the_checkers_verdicts(hall):
    scenario, loop, planner, start = hall
    rng = np.random.default_rng(0)
    qs = np.repeat(start.q[None], 400, axis=0)
    qs[:, :2] += rng.uniform([-1.0, -3.5], [13.0, 3.5], (400, 2))
    expected = np.array([loop.checker.check(q) is None for q in qs])
    np.testing.assert_array_equal(loop.checker.free_many(qs, 3.0), expected)
    np.testing.assert_array_equal(loop.checker.free_many(qs, 0.5), expected)
    assert 0 < expected.sum() < len(qs)


def test_a_rigid_move_checked_at_once_gives_the_checkers_verdicts(hall):
    scenario, loop, planner, start = hall
    rng = np.random.default_rng(3)
    # Along the floor (a plane checked once) over the whole hall, and off it (the floor checked at every position).
    for offsets in (np.c_[rng.uniform(-1.0, 13.0, 1500), rng.uniform(-3.5, 3.5, 1500), np.zeros(1500)],
                    np.c_[rng.uniform(-1.0, 13.0, 300), rng.uniform(-3.5, 3.5, 300), rng.uniform(-0.6, 0.3, 300)]):
        qs = np.repeat(start.q[None], len(offsets), axis=0)
        qs[:, :3] += offsets
        expected = loop.checker.free_many(qs, 3.0)
        np.testing.assert_array_equal(loop.checker.free_translated(start.q, offsets, 3.0), expected)
        np.testing.assert_array_equal(loop.checker.free_translated(start.q, offsets, 1.0), expected)
        assert 0.2 * len(qs) < expected.sum() < 0.9 * len(qs)
        for k in rng.choice(len(qs), 40, replace=False):
            assert expected[k] == (loop.checker.check(qs[k]) is None)
    # A cylinder (pipe: the inspected pipe is bounded, checked at every position) moved along its axis.
    pipe = ClosedLoop.build(load_scenario("pipe"))
    q0 = pipe.start_state().q
    offsets = np.outer(np.linspace(-2.0, 2.0, 200), pipe.scenario.tip_surface.axis)
    qs = np.repeat(q0[None], len(offsets), axis=0)
    qs[:, :3] += offsets
    expected = pipe.checker.free_many(qs, 3.0)
    np.testing.assert_array_equal(pipe.checker.free_translated(q0, offsets), expected)
    assert 0 < expected.sum() < len(qs)


def test_the_scene_grid_holds_the_reference_footprints_verdicts(hall):
    scenario, loop, planner, start = hall
    lead_cache.clear_cache()
    entry = scene_lead(loop, planner.space.lower[:2], planner.space.upper[:2])
    grid = entry.footprint("robot").free
    rng = np.random.default_rng(1)
    for _ in range(150):
        c = (int(rng.integers(grid.shape[0])), int(rng.integers(grid.shape[1])))
        assert grid[c] == entry.nominal._check(entry.grid.centre(c)), c


def test_the_cached_lead_equals_a_freshly_computed_one(hall):
    scenario, loop, planner, start = hall
    s0, goal_s, lower, upper = _ends(loop, planner, scenario, start)
    lead_cache.clear_cache()
    fresh, built = compute_fast_lead(loop, s0, goal_s, lower, upper)
    assert fresh is not None and built > 0
    # The same scene loaded again (another ClosedLoop, as a benchmark worker or the search worker builds) hits it.
    other = ClosedLoop.build(load_hall(40, 1))
    cached, built_again = compute_fast_lead(other, s0, goal_s, lower, upper)
    assert built_again == 0.0
    for name in ("points", "tips", "spread", "reach", "width"):
        np.testing.assert_array_equal(getattr(cached, name), getattr(fresh, name))
    assert cached.length_m == fresh.length_m
    assert (cached.footprint, cached.free_cells) == (fresh.footprint, fresh.free_cells)
    # The lead crosses the hall, and agrees with the reference's within the grid's ties.
    reference = compute_lead(loop, start.q, s0, goal_s, lower, upper)
    assert abs(fresh.length_m - reference.length_m) < 0.1 * reference.length_m
    assert fresh.length_m > 0.95 * np.linalg.norm(fresh.tips[-1] - fresh.tips[0])


def _cells_near(points, boxes, radius):
    """Which points lie within radius of one of the boxes (centre, half extents), computed here on its own."""
    near = np.zeros(len(points), dtype=bool)
    for centre, half in boxes:
        gap = np.maximum(np.abs(points - centre) - half, 0.0)
        near |= np.linalg.norm(gap, axis=1) <= radius
    return near


def test_a_scene_change_checks_again_exactly_the_cells_it_can_touch(hall):
    scenario, _, planner, start = hall
    lower, upper = planner.space.lower[:2], planner.space.upper[:2]
    loop = ClosedLoop.build(scenario)          # its own: the live scene changes it in place
    lead_cache.clear_cache()
    before = scene_lead(loop, lower, upper)
    old = {name: before.footprint(name).free.copy() for name in ("robot", "tip")}
    # A column moved 0.5 m sideways and a crate put on the hall's axis, through the live scene.
    columns = [o for o in scenario.obstacles if o.name.startswith("column")]
    column = min(columns, key=lambda o: np.linalg.norm(o.placement.translation[:2]))
    moved = column.placement.translation + [0.0, 0.5, 0.0]
    crate = np.array([2.0, 0.0, 0.25])
    snapshot = LiveScene(scenario).apply([
        SceneObject(column.name, Operation.MOVE, pose=Pose(tuple(moved))),
        SceneObject("crate", Operation.ADD, pose=Pose(tuple(crate)), primitives=(Primitive("box", (0.5, 0.5, 0.5)),))])
    use_scene(loop, snapshot)
    after = scene_lead(loop, lower, upper)
    assert after is not before and after.base_key == before.base_key
    updated = {name: after.grids[name] for name in ("robot", "tip")}
    # The updated grids are those a fresh build of the changed scene gives.
    lead_cache.clear_cache()
    fresh = scene_lead(loop, lower, upper)
    assert fresh.updated_cells == 0
    for name in ("robot", "tip"):
        np.testing.assert_array_equal(updated[name].free, fresh.footprint(name).free)
        np.testing.assert_array_equal(updated[name].near_wall, fresh.footprint(name).near_wall)
    # Only the cells within the changed obstacles' reach (before and after) were checked again, and they are where
    # the grids changed: the robot's vehicle within the robot's reach plus the margin, the tip within its radius.
    r, h = column.size
    boxes = [(column.placement.translation, np.array([r, r, h / 2])), (moved, np.array([r, r, h / 2])),
             (crate, np.full(3, 0.25))]
    centres = after._centres().reshape(-1, 2)
    vehicle = start.q[:3] + scenario.tip_surface.point(centres) - scenario.tip_surface.point(before.nominal.start_s)
    robot_region = _cells_near(vehicle, boxes, loop.checker.reach + loop.checker.margin)
    tip_region = _cells_near(scenario.tip_surface.point(centres), boxes,
                             max(scenario.tip_radius, 1e-3) + loop.checker.margin)
    assert after.updated_cells == robot_region.sum() + tip_region.sum() < 0.15 * 2 * len(centres)
    for name, region in (("robot", robot_region), ("tip", tip_region)):
        changed = (updated[name].free != old[name]).reshape(-1)
        assert changed.any() and not (changed & ~region).any()
    # The lead over the updated grids is the fresh one's.
    s0, goal_s = before.nominal.start_s, planner.goal_point(scenario.goal)
    a, b = after.lead(s0, goal_s, np.inf), fresh.lead(s0, goal_s, np.inf)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.width, b.width)


def test_another_scene_altogether_is_built_afresh_not_updated(hall):
    """Two halls of one size and density differ in every column: checking nearly every cell again against
    every changed box costs more than a fresh build (measured 1.9-3.6 s against 0.2-0.35 s on 400 columns), so
    the second hall's grids are built afresh, and equal a fresh build in a process that never saw the first."""
    _, loop, planner, _ = hall
    lower, upper = planner.space.lower[:2], planner.space.upper[:2]
    lead_cache.clear_cache()
    first = scene_lead(loop, lower, upper)
    first.footprint("robot")
    other = ClosedLoop.build(load_hall(40, 2))
    second = scene_lead(other, lower, upper)
    assert second.base_key == first.base_key and second.key != first.key
    grid = second.footprint("robot").free.copy()
    assert second.updated_cells == 0
    lead_cache.clear_cache()
    np.testing.assert_array_equal(grid, scene_lead(other, lower, upper).footprint("robot").free)


def test_the_key_follows_the_scene_content(hall):
    scenario, loop, planner, start = hall
    lower, upper = planner.space.lower[:2], planner.space.upper[:2]
    key = scene_key(loop, lower, upper, GuideConfig(), ())
    assert scene_key(ClosedLoop.build(load_hall(40, 1)), lower, upper, GuideConfig(), ()) == key
    moved = hall_scenario(40, 1)
    moved["obstacles"][7]["position"][0] += 0.01
    assert scene_key(ClosedLoop.build(parse_scenario(moved)), lower, upper, GuideConfig(), ()) != key
    assert scene_key(loop, lower, upper, GuideConfig(), (FlexibleRange("base_height", 0.3, 0.7),)) != key


def test_the_corridor_search_finds_the_full_searchs_path_cost_or_falls_back():
    rng = np.random.default_rng(2)
    for trial in range(20):
        free = rng.random((60, 90)) > 0.3
        free[0, 0] = free[-1, -1] = True
        near = lead_cache._near_wall(free)
        full = corridor_astar(free, near, (0, 0), (59, 89), 0.2, 0.2, 3.0, coarse=1)
        banded = corridor_astar(free, near, (0, 0), (59, 89), 0.2, 0.2, 3.0)
        assert (full is None) == (banded is None)
        if banded is not None:
            steps = np.abs(np.diff(banded, axis=0))
            assert steps.max() == 1 and np.all(free[banded[:, 0], banded[:, 1]])
            assert tuple(banded[0]) == (0, 0) and tuple(banded[-1]) == (59, 89)
    # A wall with one gap far outside the straight corridor: the banded search still finds it.
    free = np.ones((40, 200), dtype=bool)
    free[20, :] = False
    free[20, 199] = True
    path = corridor_astar(free, lead_cache._near_wall(free), (0, 0), (39, 0), 0.2, 0.2, 3.0)
    assert path is not None and (20, 199) in map(tuple, path)


def test_the_fast_lead_on_a_cylinder_and_with_postures():
    for name in ("pipe", "low_passage"):
        scenario = load_scenario(name)
        loop = ClosedLoop.build(scenario)
        planner = ControlAwarePlanner(loop)
        start = loop.start_state()
        s0, goal_s, lower, upper = _ends(loop, planner, scenario, start)
        flexible = planner._lead_flexible()
        fast, _ = compute_fast_lead(loop, s0, goal_s, lower, upper, GuideConfig(), flexible=flexible)
        reference = compute_lead(loop, start.q, s0, goal_s, lower, upper, GuideConfig(), flexible=flexible)
        assert fast.footprint == reference.footprint
        assert abs(fast.length_m - reference.length_m) < 0.15 * reference.length_m
        if name == "low_passage":
            assert fast.footprint == "posture" and fast.needs_posture.any()
            # Where the nominal posture does not fit, the spans are those the reference finds under the beam.
            ref = reference.posture_range[reference.needs_posture]
            spans = fast.posture_range[fast.needs_posture]
            assert spans[:, :, 0].min() >= ref[:, :, 0].min() - 1e-9
            assert spans[:, :, 1].max() <= ref[:, :, 1].max() + 1e-9


def test_the_reference_lead_is_an_ablation_with_files_of_its_own():
    from aerial_cap_planner.commands.benchmark import _guide, _variant
    from aerial_cap_planner.core.planning.planner import PlannerConfig
    assert _variant(PlannerConfig(lead="reference")) == "_lead_reference"
    assert _guide(PlannerConfig(lead="reference")) == "lead, reference lead"
    assert _variant(PlannerConfig(guide="off", lead="reference")) == "_guide_off"
    with pytest.raises(ValueError):
        PlannerConfig(lead="slow")
