"""What the planning costs beyond simulating its own trajectory: the shortcuts that must not change the search.

The rejection memo (PlannerConfig.rejection_memo) and the collision checker's per-lattice-point obstacle sets give the
same trees, verdicts and statistics as the plain computation, only in less time.
"""
from dataclasses import replace

import numpy as np

from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
from aerial_cap_planner.core.scene.collision import CollisionChecker
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop

# An iteration budget (not seconds), and a seed whose goal samples meet the same nearest vertex again.
BUDGET = PlannerConfig(seed=9, time_limit=300.0, max_iterations=150)


def _search(loop, start, goal, config):
    """The plan and the number of closed-loop simulations it ran."""
    runs = []
    simulate = loop.simulator.run

    def counted(state, reference):
        runs.append(reference.t.shape[0])
        return simulate(state, reference)

    loop.simulator.run = counted
    try:
        plan = ControlAwarePlanner(loop, config).solve(start, goal)
    finally:
        del loop.simulator.run
    return plan, len(runs)


def test_the_rejection_memo_grows_the_same_tree_with_fewer_simulations(scenarios, start_states):
    loop = ClosedLoop.build(scenarios["pipe"])
    goal = scenarios["pipe"].goal
    memo, memo_runs = _search(loop, start_states["pipe"], goal, BUDGET)
    plain, plain_runs = _search(loop, start_states["pipe"], goal, replace(BUDGET, rejection_memo="off"))
    assert memo.stats.iterations == plain.stats.iterations
    assert memo.stats.rejections == plain.stats.rejections
    assert (memo.stats.accepted_nodes, memo.stats.rejected_nodes) == (plain.stats.accepted_nodes,
                                                                      plain.stats.rejected_nodes)
    np.testing.assert_array_equal(memo.tree_vertices, plain.tree_vertices)
    np.testing.assert_array_equal(memo.tree_parents, plain.tree_parents)
    assert memo.success == plain.success
    if memo.success:
        np.testing.assert_array_equal(memo.motion.q, plain.motion.q)
    assert memo_runs < plain_runs, (memo_runs, plain_runs)


def test_lattice_obstacle_sets_give_the_pairwise_verdicts_over_jumps(scenarios, start_states):
    """Configurations all over the scene, in an order that jumps and comes back (a search's extensions): every
    verdict (kind, pair) is the one of the checker without a broad phase."""
    scenario = scenarios["cluttered"]
    gridded = CollisionChecker(scenario.robot, scenario.obstacles, clearance=0.05)
    pairwise = CollisionChecker(scenario.robot, scenario.obstacles, clearance=0.05, broad_phase=False)
    rng = np.random.default_rng(4)
    q0 = start_states["cluttered"].q
    lower, upper = np.min([o.placement.translation for o in scenario.obstacles if o.bounded], axis=0), \
        np.max([o.placement.translation for o in scenario.obstacles if o.bounded], axis=0)
    qs = []
    for _ in range(300):
        q = q0.copy()
        q[:3] = rng.uniform(lower - 0.5, upper + 0.5)
        q[2] = rng.uniform(0.3, 1.5)
        qs.append(q)
    qs += qs[::-1]
    kinds = set()
    for q in qs:
        a, b = gridded.check(q), pairwise.check(q)
        assert (a is None) == (b is None)
        if a is not None:
            assert (a.kind, a.pair) == (b.kind, b.pair)
            kinds.add(a.kind)
    assert kinds == {"collision", "clearance"}
    assert len(gridded._gathered) > 10


def test_sample_state_is_sample_without_the_jerk():
    """The local trajectory's samples the reference is made of: bit for bit those of `sample`."""
    from aerial_cap_planner.core.planning.trajectory import AxisLimits, TaskState, plan_task_trajectory
    limits = [AxisLimits(0.3, 0.5, 2.0, 10.0), AxisLimits(0.4, 0.8, 3.0, 12.0)]
    rng = np.random.default_rng(2)
    for _ in range(20):
        x0 = TaskState(rng.uniform(-1, 1, 2), rng.uniform(-0.1, 0.1, 2), np.zeros(2))
        x1 = TaskState(rng.uniform(-1, 1, 2), rng.uniform(-0.1, 0.1, 2), np.zeros(2))
        trajectory = plan_task_trajectory(x0, x1, limits, quantum=1e-3)
        t = np.arange(int(round(trajectory.duration / 1e-3)) + 1) * 1e-3
        for full, state in zip(trajectory.sample(t)[:3], trajectory.sample_state(t)):
            np.testing.assert_array_equal(full, state)
