"""The control-aware planner (Algorithm 1): success, determinism, control-awareness, bad input, OMPL."""
import numpy as np
import pytest

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.planning.shortcut import ShortcutConfig, shortcut
from aerial_cap_planner.core.plan.result import replay
from aerial_cap_planner.core.plan.verification import max_deviation, replay_from_file_samples
from scene_helpers import without_margin

# Budgets are iterations, not seconds, so that a loaded CI machine plans the same thing.
BUDGET = PlannerConfig(seed=3, time_limit=300.0, max_iterations=1500)


@pytest.fixture(scope="module")
def pipe(scenarios, start_states):
    loop = ClosedLoop.build(without_margin(scenarios["pipe"]))
    planner = ControlAwarePlanner(loop, BUDGET)
    plan = planner.solve(start_states["pipe"], scenarios["pipe"].goal)
    return loop, planner, plan


def test_pipe_plan_reaches_the_goal_on_the_surface(pipe, scenarios):
    loop, planner, plan = pipe
    assert plan.success, plan.failure_reason
    s = plan.stats
    assert s.accepted_nodes >= 1 and s.trajectory_time_s > 0 and s.path_length_m > 0
    # the timed parts (steering, collision, neighbour search, path, guide) lie within the planning time and
    # account for most of it (92-93 % on this query, 2026-12-22): the rest is sampling and bookkeeping
    assert 0.5 * s.planning_time_s <= sum(s.time_s.values()) <= s.planning_time_s
    goal = scenarios["pipe"].tip_surface.point(scenarios["pipe"].tip_surface.coordinates(scenarios["pipe"].goal))
    assert np.linalg.norm(plan.motion.tip[-1] - goal) < BUDGET.goal_tolerance
    # the desired tip never leaves the pipe: planned in surface coordinates
    assert np.abs(scenarios["pipe"].tip_surface.signed_distance(plan.trajectory.tip)).max() < 1e-9
    # the last link stays normal to the surface: pointing reference is -n
    assert plan.trajectory.components[:2] == ("tip_position", "tip_pointing")
    assert_ends_at_rest(plan, BUDGET)


def test_predicted_motion_is_valid_and_reproduced_by_the_controller(pipe, scenarios):
    loop, planner, plan = pipe
    assert plan.motion.violation is None
    exact = replay(loop, plan.start, plan.trajectory, planner.space)
    assert exact.valid
    assert max_deviation(exact.t, exact.tip, plan.motion.t, plan.motion.tip) < 1e-9
    # as a user would: from the 10 ms samples of plan.json, interpolated back to 1 ms
    from_file = replay_from_file_samples(loop, plan)
    assert from_file["valid"], from_file["violation"]
    assert from_file["max_tip_deviation_m"] < 1e-3


def test_plan_file_gives_back_its_task_trajectory(pipe, scenarios, tmp_path):
    """write_plan then read_trajectory: the 10 ms samples of the plan, NaN (inactive components) included;
    anything but a successful plan file is refused with a clear error."""
    import json

    from aerial_cap_planner.core.plan.file_format import PERIOD, read_trajectory, write_plan
    loop, planner, plan = pipe
    path = tmp_path / "plan.json"
    write_plan(path, plan, scenarios["pipe"], BUDGET)
    read = read_trajectory(path)
    written = plan.trajectory.every(PERIOD)
    assert read.components == written.components
    assert np.array_equal(read.t, written.t) and np.array_equal(read.level, written.level)
    for name in ("y", "yd", "ydd"):
        assert np.array_equal(getattr(read, name), getattr(written, name), equal_nan=True)
    failed = json.loads(path.read_text())
    del failed["task_trajectory"]
    failed.update(success=False, failure_reason="no valid path within the budget")
    path.write_text(json.dumps(failed))
    with pytest.raises(ValueError, match="no valid path within the budget"):
        read_trajectory(path)
    path.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(ValueError, match="not a plan file"):
        read_trajectory(path)


def test_identical_seed_gives_an_identical_plan(pipe, scenarios, start_states):
    loop, planner, plan = pipe
    again = ControlAwarePlanner(ClosedLoop.build(without_margin(scenarios["pipe"])), BUDGET).solve(
        start_states["pipe"], scenarios["pipe"].goal)
    assert np.array_equal(plan.trajectory.y, again.trajectory.y, equal_nan=True)
    assert np.array_equal(plan.motion.q, again.motion.q)
    assert plan.stats.accepted_nodes == again.stats.accepted_nodes


def test_pruned_neighbour_search_grows_the_same_tree_as_the_full_scan(pipe, scenarios, start_states):
    from dataclasses import replace
    loop, planner, plan = pipe
    scan = ControlAwarePlanner(ClosedLoop.build(without_margin(scenarios["pipe"])), replace(BUDGET, nearest="scan"))
    again = scan.solve(start_states["pipe"], scenarios["pipe"].goal)
    assert np.array_equal(plan.tree_parents, again.tree_parents)
    assert np.array_equal(plan.motion.q, again.motion.q)
    assert again.stats.metric_evaluations == 0 < plan.stats.metric_evaluations


def test_index_grows_the_same_tree_as_the_pruned_scan_when_its_candidates_cover_the_tree(pipe, scenarios,
                                                                                         start_states):
    """The index's path (from the first vertex, candidates beyond the tree's size): every query is certified and
    the tree is the default search's (below 2000 vertices the default searches the whole tree), node for node."""
    from dataclasses import replace
    loop, planner, plan = pipe
    indexed = ControlAwarePlanner(ClosedLoop.build(without_margin(scenarios["pipe"])),
                                  replace(BUDGET, nearest_exact_below=1, nearest_candidates=10 ** 6))
    again = indexed.solve(start_states["pipe"], scenarios["pipe"].goal)
    assert np.array_equal(plan.tree_parents, again.tree_parents)
    assert np.array_equal(plan.motion.q, again.motion.q)
    assert plan.stats.indexed_queries == 0 < again.stats.indexed_queries == again.stats.certified_queries


def test_warm_up_leaves_the_next_plan_unchanged(pipe, scenarios, start_states):
    loop, planner, plan = pipe
    fresh = ControlAwarePlanner(ClosedLoop.build(without_margin(scenarios["pipe"])), BUDGET)
    fresh.warm_up(start_states["pipe"])
    again = fresh.solve(start_states["pipe"], scenarios["pipe"].goal)
    assert np.array_equal(plan.motion.q, again.motion.q)


def test_shortcut_is_no_longer_and_stays_control_aware(pipe):
    loop, planner, plan = pipe
    short = shortcut(planner, plan, ShortcutConfig(attempts=15, time_budget=120.0))
    assert short.stats.trajectory_time_s <= plan.stats.trajectory_time_s + 1e-9
    info = short.stats.shortcut
    assert info["trajectory_time_after_s"] <= info["trajectory_time_before_s"]
    result = replay(loop, short.start, short.trajectory, planner.space)
    assert result.valid
    assert max_deviation(result.t, result.tip, short.motion.t, short.motion.tip) < 1e-9
    # Checks that do not go through the shortcut's own bookkeeping or the simulator's verdict. The shortened
    # reference starts where the plan starts, ends at the same goal, and obeys the task limits (Sec. VI-A) in
    # surface coordinates, by finite differences of its samples:
    scenario, surface = loop.scenario, loop.scenario.tip_surface
    trajectory = short.trajectory
    assert np.allclose(trajectory.tip[0], plan.trajectory.tip[0], atol=1e-12)
    assert np.allclose(trajectory.tip[-1], plan.trajectory.tip[-1], atol=BUDGET.goal_tolerance)
    s = surface.coordinates(trajectory.tip)
    s[:, 1] = np.unwrap(s[:, 1])
    s_dot = np.gradient(s, trajectory.t, axis=0)
    s_ddot = np.gradient(s_dot, trajectory.t, axis=0)
    assert np.all(np.abs(s_dot).max(axis=0) <= scenario.limits.velocity[:2] * 1.01 + 1e-6)
    assert np.all(np.abs(s_ddot).max(axis=0) <= scenario.limits.acceleration[:2] * 1.02 + 1e-3)
    # ... and the executed tip of the replay stays on the pipe and on the reference, within the tracking bound.
    bound = loop.plant_model.limits.tracking_error
    assert np.abs(surface.signed_distance(result.tip)).max() < bound
    assert np.linalg.norm(result.tip - result.tip_desired, axis=1).max() < bound
    lo, hi = scenario.limits.workspace_min, scenario.limits.workspace_max
    assert np.all(result.tip >= lo - 1e-9) and np.all(result.tip <= hi + 1e-9)


@pytest.mark.parametrize("goal, words", [
    ([0.0, 0.0, 1.62], "inside obstacle 'valve'"),          # on the pipe, under the valve actuator
    ([0.5, 0.0, 2.2], "off the inspection surface"),
    ([2.5, 0.0, 1.615], "outside the task region"),         # beyond the supports
    ([0.3, 0.0, float("nan")], "finite"),
])
def test_bad_goals_fail_fast_with_a_reason(goal, words, scenarios, start_states):
    planner = ControlAwarePlanner(ClosedLoop.build(without_margin(scenarios["pipe"])), BUDGET)
    plan = planner.solve(start_states["pipe"], np.array(goal))
    assert not plan.success
    assert words in plan.failure_reason
    assert plan.stats.iterations == 0


def test_a_start_within_the_margin_of_an_obstacle_fails_fast_naming_it(scenarios, start_states):
    """A box 40 mm from the vehicle at the start (margin 50 mm): refused before any iteration, the pair named;
    the same box 60 mm away is a valid start (the search runs)."""
    import dataclasses

    import pinocchio as pin

    from aerial_cap_planner.core.scene.collision import Obstacle
    scenario, start = scenarios["pipe"], start_states["pipe"]
    verdicts = {}
    for gap in (0.04, 0.06):
        # the box beside the vehicle, moved along y until the robot's clearance to the scene is the gap
        centre = start.q[:3] + np.array([0.0, -0.3, 0.0])
        lo, hi = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            box = Obstacle("side_box", "box", pin.SE3(np.eye(3), centre - [0.0, mid, 0.0]), size=(0.1, 0.1, 0.1))
            near = ClosedLoop.build(dataclasses.replace(scenario, obstacles=tuple(scenario.obstacles) + (box,)))
            d, _ = near.checker.clearance_at(start.q)
            lo, hi = (lo, mid) if d > gap else (mid, hi)
        planner = ControlAwarePlanner(near, PlannerConfig(seed=0, time_limit=300.0, max_iterations=3))
        verdicts[gap] = planner.solve(start, scenario.goal)
    refused = verdicts[0.04]
    assert not refused.success and refused.stats.iterations == 0
    assert "the start is not a valid state" in refused.failure_reason and "side_box" in refused.failure_reason
    assert verdicts[0.06].stats.iterations > 0


def test_floor_goal_outside_the_workspace(scenarios, start_states):
    planner = ControlAwarePlanner(ClosedLoop.build(without_margin(scenarios["cluttered"])), BUDGET)
    plan = planner.solve(start_states["cluttered"], np.array([5.0, 0.0, 0.0]))
    assert not plan.success and "outside" in plan.failure_reason


def test_unreachable_within_the_budget_reports_the_closest_approach(scenarios, start_states):
    planner = ControlAwarePlanner(ClosedLoop.build(without_margin(scenarios["cluttered"])),
                                  PlannerConfig(seed=0, time_limit=300.0, max_iterations=5))
    plan = planner.solve(start_states["cluttered"], scenarios["cluttered"].goal)
    assert not plan.success
    assert "no valid path within the budget (5 iterations" in plan.failure_reason
    assert "closest approach" in plan.failure_reason


def test_runs_inside_ompl_simple_setup_and_benchmark(scenarios, start_states):
    from ompl import tools as ot

    from aerial_cap_planner.core.planning.ompl_planner import simple_setup
    loop = ClosedLoop.build(without_margin(scenarios["pipe"]))
    setup, planner = simple_setup(loop, start_states["pipe"], scenarios["pipe"].goal, BUDGET)
    setup.solve(600.0)
    assert setup.haveExactSolutionPath()
    assert planner.last_plan.success
    assert setup.getSolutionPath().getStateCount() == planner.last_plan.path_states.shape[0]
    bench = ot.Benchmark(setup, "control_aware")
    bench.addPlanner(planner)
    request = ot.Request(maxTime=600.0, maxMem=8192.0, runCount=2, displayProgress=False,
                         saveConsoleOutput=False, simplify=False)
    bench.benchmark(request)
    runs = bench.getRecordedExperimentData().planners[0].runs
    assert len(runs) == 2
    assert all(run.to_dict()["solved BOOLEAN"] == "1" for run in runs)
    del bench


@pytest.fixture(scope="module")
def low_passage():
    from aerial_cap_planner.core.scene.scenario import load_scenario
    scenario = without_margin(load_scenario("low_passage"))
    loop = ClosedLoop.build(scenario)
    return scenario, loop, loop.start_state()


def test_flexible_task_passes_under_the_beam_and_shrinks_back(low_passage):
    scenario, loop, start = low_passage
    # The flexible task's mechanism on the paper's uniform sampling: the lead (here the tip's, docs/planner.md)
    # changes which samples are drawn, and with it which seeds pass within this iteration budget.
    config = PlannerConfig(seed=14, time_limit=300.0, max_iterations=3000, flexible="global", guide="off")
    plan = ControlAwarePlanner(loop, config).solve(start, scenario.goal)
    assert plan.success, plan.failure_reason
    assert [(e["kind"], e["level"]) for e in plan.stats.enlargements] == [("enlarge", 1), ("shrink", 0)]
    assert plan.trajectory.components[-1] == "base_height"
    assert set(np.unique(plan.trajectory.level)) == {0, 1}       # planned height under the beam only
    q = plan.motion.q
    beam = next(o for o in scenario.obstacles if o.name == "beam")
    beam_bottom = beam.placement.translation[2] - 0.5 * beam.size[2]
    under = np.abs(q[:, 0] - beam.placement.translation[0]) < 0.5 * beam.size[0]
    assert under.any() and q[under, 2].max() < beam_bottom      # the vehicle's centre went below the beam
    assert plan.motion.valid
    # the shared closed loop is left with the scenario's own task after the query, a replay and shortcutting
    assert loop.controller.task.names == ("tip_position",)
    planner = ControlAwarePlanner(loop, config)
    assert replay(loop, plan.start, plan.trajectory, planner.space).valid
    assert loop.controller.task.names == ("tip_position",)
    shortened = shortcut(planner, plan, ShortcutConfig(attempts=3, time_budget=120.0))
    assert loop.controller.task.names == ("tip_position",)
    for p in (plan, shortened):
        assert_ends_at_rest(p, config)


def assert_ends_at_rest(plan, config):
    """The plan's last state has the whole robot at rest, the reference holds the goal after the arrival, and the
    settle time is where the speed last exceeded the threshold."""
    assert plan.stats.settle_time_s is not None and 0.0 <= plan.stats.settle_time_s <= config.settle_limit + 0.5
    speeds = np.abs(plan.motion.v).max(axis=1)
    assert speeds[-1] <= config.rest_speed and plan.stats.final_speed == pytest.approx(speeds[-1])
    after = plan.motion.t >= plan.arrival_time + plan.stats.settle_time_s - 1e-9
    assert speeds[after].max() <= config.rest_speed
    if plan.stats.settle_time_s > 0:
        assert speeds[plan.motion.t < plan.arrival_time + plan.stats.settle_time_s - 1e-9].max() > config.rest_speed
    # The sample at the arrival instant ends the last move: a flexible component planned there may still change
    # at that instant, when the hold hands it back to the controller's null space.
    held = plan.trajectory.t > plan.arrival_time + 1e-9
    assert np.nanmax(np.ptp(plan.trajectory.y[held], axis=0)) < 1e-12
    assert np.nanmax(np.abs(plan.trajectory.yd[held])) < 1e-12


def test_partial_edges_switch_keeps_or_drops_the_valid_prefix(low_passage):
    """`partial_edges on` keeps the valid part of an extension that hits the beam as a vertex; `off` (the paper's
    rule) adds a vertex only for a wholly valid extension."""
    scenario, loop, start = low_passage
    stats = {}
    for rule in ("on", "off"):
        config = PlannerConfig(seed=14, time_limit=300.0, max_iterations=300, flexible="off", partial_edges=rule)
        stats[rule] = ControlAwarePlanner(loop, config).solve(start, scenario.goal).stats
    assert stats["on"].partial_extensions > 0
    assert stats["off"].partial_extensions == 0 and stats["off"].rejections.get("collision", 0) > 0


def test_without_the_flexible_task_the_beam_blocks_the_search(low_passage):
    scenario, loop, start = low_passage
    config = PlannerConfig(seed=14, time_limit=300.0, max_iterations=1500, flexible="off")
    plan = ControlAwarePlanner(loop, config).solve(start, scenario.goal)
    assert not plan.success and "no valid path within the budget" in plan.failure_reason
    assert plan.stats.enlargements == []
    # the tip never got past the beam (start 1.8 m before it, goal 1.8 m after it)
    assert plan.stats.closest_goal_distance_m > 1.8
    assert plan.stats.rejections.get("collision", 0) > 0
