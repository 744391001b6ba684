"""Tests of the snap-limited local trajectory generator (aerial_cap_planner.core.planning.trajectory)."""
import math

import numpy as np
import pytest
from scipy.optimize import linprog

from aerial_cap_planner.core.planning.trajectory import (
    NEAR_OPTIMAL_FACTOR,
    AxisLimits,
    AxisProfile,
    TaskState,
    TaskTrajectory,
    TrajectoryInfeasible,
    admissible_velocity_range,
    min_time_profile,
    plan_task_trajectory,
    profile_with_duration,
)

RTOL = 1e-9
END_TOL = 1e-9


def random_limits(rng) -> AxisLimits:
    return AxisLimits(rng.uniform(0.3, 3.0), rng.uniform(0.5, 5.0), rng.uniform(1.0, 30.0), rng.uniform(5.0, 300.0))


def random_state(rng, lim: AxisLimits, at_end: bool) -> tuple[float, float]:
    """(v, a): a uniform in [-a_max, a_max], v uniform in its admissible range; 20 % boundary values each."""
    while True:
        if rng.random() > 0.2:
            a = rng.uniform(-lim.a_max, lim.a_max)
        else:
            a = float(rng.choice([-lim.a_max, 0.0, lim.a_max]))
        lo, hi = admissible_velocity_range(a, lim, at_end)
        if lo <= hi:
            break
    if rng.random() > 0.2:
        return rng.uniform(lo, hi), a
    return float(rng.choice([lo, hi, 0.0 if lo <= 0.0 <= hi else lo])), a


def random_pair(rng, m: int):
    limits = [random_limits(rng) for _ in range(m)]
    kind = rng.random()
    if kind < 0.1:                                   # rest to rest
        s0 = [(0.0, 0.0)] * m
        s1 = [(0.0, 0.0)] * m
    else:
        s0 = [random_state(rng, lim, False) for lim in limits]
        s1 = [random_state(rng, lim, True) for lim in limits]
    y0 = rng.uniform(-3.0, 3.0, m)
    if kind > 0.85:                                  # tiny displacements
        y1 = y0 + rng.choice([0.0, 1e-6, -1e-6], m)
    else:
        y1 = rng.uniform(-3.0, 3.0, m)
    x0 = TaskState(y0, [s[0] for s in s0], [s[1] for s in s0])
    x1 = TaskState(y1, [s[0] for s in s1], [s[1] for s in s1])
    return x0, x1, limits


def boundary_times(traj: TaskTrajectory) -> np.ndarray:
    t = np.unique(np.concatenate([ax.t0[1:] for ax in traj.axes]))
    return t[(t > 0.0) & (t < traj.duration)]


def check_trajectory(traj: TaskTrajectory, x1_target: np.ndarray, limits) -> None:
    """End state, limits on a dense sampling, continuity of acceleration and jerk, synchronization."""
    T = traj.duration
    for ax in traj.axes:                             # synchronized
        assert abs(ax.duration - T) <= RTOL * max(1.0, T)
    y, yd, ydd, yddd = traj.sample(T)
    x1 = TaskState.from_vector(x1_target)
    assert np.max(np.abs(y - x1.y)) <= END_TOL
    assert np.max(np.abs(yd - x1.yd)) <= END_TOL
    assert np.max(np.abs(ydd - x1.ydd)) <= END_TOL
    assert np.max(np.abs(yddd)) <= END_TOL

    V, A, J, S = (np.array([getattr(lim, n) for lim in limits]) for n in ("v_max", "a_max", "j_max", "s_max"))
    tb = boundary_times(traj)
    t = np.sort(np.concatenate([np.linspace(0.0, T, 2001), tb]))
    _, yd, ydd, yddd = traj.sample(t)
    assert np.all(np.abs(yd) <= V * (1.0 + RTOL))
    assert np.all(np.abs(ydd) <= A * (1.0 + RTOL))
    assert np.all(np.abs(yddd) <= J * (1.0 + RTOL))

    if tb.size:                                      # a finite step across every segment boundary
        h = 1e-7 * max(T, 1.0)
        _, _, a_l, j_l = traj.sample(tb - h)
        _, _, a_r, j_r = traj.sample(tb + h)
        assert np.all(np.abs(a_r - a_l) <= 2.0 * h * J * (1.0 + 1e-6) + 1e-12)
        assert np.all(np.abs(j_r - j_l) <= 2.0 * h * S * (1.0 + 1e-6) + 1e-12)


def test_random_pairs_are_exact_feasible_continuous_and_synchronized():
    rng = np.random.default_rng(20180601)
    n_axes = 0
    for _ in range(2000):
        m = int(rng.integers(1, 6))
        x0, x1, limits = random_pair(rng, m)
        traj = plan_task_trajectory(x0, x1, limits)
        check_trajectory(traj, x1.as_vector(), limits)
        assert np.array_equal(traj.start.y, x0.y) and np.allclose(traj.end.as_vector(), x1.as_vector(), atol=1e-12)
        n_axes += m
    assert n_axes > 5000


def test_single_axis_profiles_hit_the_end_state():
    rng = np.random.default_rng(7)
    for _ in range(500):
        lim = random_limits(rng)
        (v0, a0), (v1, a1) = random_state(rng, lim, False), random_state(rng, lim, True)
        p0, p1 = rng.uniform(-3.0, 3.0, 2)
        prof = min_time_profile(p0, v0, a0, p1, v1, a1, lim)
        assert isinstance(prof, AxisProfile)
        p, v, a, j = prof.end_state()
        assert max(abs(p - p1), abs(v - v1), abs(a - a1), abs(j)) <= END_TOL
        assert np.all(np.diff(prof.t0) > 0.0) and np.all(np.isin(np.abs(prof.snap), [0.0, lim.s_max]))


def test_wrapping_takes_the_shorter_way_and_does_not_rewrap():
    limits = [AxisLimits(1.0, 2.0, 10.0, 100.0), AxisLimits(2.0, 4.0, 20.0, 200.0)]
    x0 = TaskState([0.5, 3.0], [0.0, 0.1], [0.0, 0.0])
    x1 = TaskState([0.6, -3.0], [0.0, 0.0], [0.0, 0.0])
    wrapped = plan_task_trajectory(x0, x1, limits, wrap=[False, True])
    plain = plan_task_trajectory(x0, x1, limits)
    assert wrapped.duration < plain.duration
    target = 2.0 * math.pi - 3.0            # -3 + 2 pi, 0.283 rad ahead of 3.0
    assert wrapped.end.y[1] == pytest.approx(target)
    t, y, _, _ = wrapped.sample_uniform(1e-3)
    assert np.all(np.abs(np.diff(y[:, 1])) < 1e-2)          # continuous, not re-wrapped
    assert y[-1, 1] == pytest.approx(target, abs=1e-9) and np.max(y[:, 1]) <= target + 1e-9
    check_trajectory(wrapped, np.array([0.6, target, 0.0, 0.0, 0.0, 0.0]), limits)
    # Randomly: the wrapped displacement never exceeds pi.
    rng = np.random.default_rng(3)
    for _ in range(200):
        x0, x1, limits = random_pair(rng, 2)
        traj = plan_task_trajectory(x0, x1, limits, wrap=[True, False])
        assert abs(traj.end.y[0] - x0.y[0]) <= math.pi + 1e-12
        turns = (traj.end.y[0] - x1.y[0]) / (2.0 * math.pi)
        assert turns == pytest.approx(round(turns))
        check_trajectory(traj, np.concatenate([traj.end.y, x1.yd, x1.ydd]), limits)


def test_durations_in_a_gap_raise_the_common_duration():
    """v0 = v1 = v_max over a short distance: slightly longer durations need a dip deeper than possible."""
    lim = AxisLimits(1.0, 2.0, 10.0, 100.0)
    t_min = min_time_profile(0.0, 1.0, 0.0, 0.3, 1.0, 0.0, lim).duration
    assert t_min == pytest.approx(0.3)
    assert profile_with_duration(0.0, 1.0, 0.0, 0.3, 1.0, 0.0, lim, 1.0) is None
    assert profile_with_duration(0.0, 1.0, 0.0, 0.3, 1.0, 0.0, lim, 0.2) is None       # below the minimum
    assert profile_with_duration(0.0, 1.0, 0.0, 0.3, 1.0, 0.0, lim, 3.0).duration == pytest.approx(3.0)
    # The second axis alone would take ~1 s, inside the gap of the first one.
    x0 = TaskState([0.0, 0.0], [1.0, 0.0], [0.0, 0.0])
    x1 = TaskState([0.3, 0.5], [1.0, 0.0], [0.0, 0.0])
    limits = [lim, lim]
    slow = min_time_profile(0.0, 0.0, 0.0, 0.5, 0.0, 0.0, lim).duration
    assert t_min < slow and profile_with_duration(0.0, 1.0, 0.0, 0.3, 1.0, 0.0, lim, slow) is None
    traj = plan_task_trajectory(x0, x1, limits)
    assert traj.duration > slow
    check_trajectory(traj, x1.as_vector(), limits)
    # The raised duration is the start of the next branch: just below it the first axis is infeasible.
    assert profile_with_duration(0.0, 1.0, 0.0, 0.3, 1.0, 0.0, lim, traj.duration * (1 - 1e-6)) is None


def test_profile_with_duration_hits_duration_and_end_state():
    rng = np.random.default_rng(11)
    n_found = 0
    for _ in range(300):
        lim = random_limits(rng)
        (v0, a0), (v1, a1) = random_state(rng, lim, False), random_state(rng, lim, True)
        p0, p1 = rng.uniform(-3.0, 3.0, 2)
        t_min = min_time_profile(p0, v0, a0, p1, v1, a1, lim).duration
        T = t_min * rng.uniform(1.0, 3.0)
        prof = profile_with_duration(p0, v0, a0, p1, v1, a1, lim, T)
        if prof is None:
            continue
        n_found += 1
        assert prof.duration == pytest.approx(T, rel=1e-12)
        p, v, a, j = prof.end_state()
        assert max(abs(p - p1), abs(v - v1), abs(a - a1), abs(j)) <= END_TOL
        t = np.linspace(0.0, T, 1001)
        _, vs, as_, js = prof.evaluate(t)
        assert np.all(np.abs(vs) <= lim.v_max * (1 + RTOL)) and np.all(np.abs(as_) <= lim.a_max * (1 + RTOL))
        assert np.all(np.abs(js) <= lim.j_max * (1 + RTOL))
    assert n_found > 280


def test_inadmissible_states_raise():
    lim = AxisLimits(1.0, 2.0, 10.0, 100.0)
    with pytest.raises(TrajectoryInfeasible):
        min_time_profile(0.0, 1.0, 0.5, 1.0, 0.0, 0.0, lim)        # at v_max and still accelerating
    with pytest.raises(TrajectoryInfeasible):
        min_time_profile(0.0, 0.0, 0.0, 1.0, -1.0, 0.5, lim)       # ends at -v_max, came from below it
    with pytest.raises(TrajectoryInfeasible):
        min_time_profile(0.0, 0.0, 2.5, 1.0, 0.0, 0.0, lim)        # beyond a_max
    assert isinstance(TrajectoryInfeasible("x"), ValueError)
    # Round-off beyond a limit is clamped.
    prof = min_time_profile(0.0, 1.0 + 1e-12, 0.0, 1.0, 0.0, 0.0, lim)
    assert prof.end_state()[0] == pytest.approx(1.0, abs=END_TOL)


def test_equal_states_give_a_zero_duration_trajectory():
    limits = [AxisLimits(1.0, 2.0, 10.0, 100.0)] * 3
    x = TaskState([0.1, 0.2, 0.3], [0.3, 0.0, -0.2], [0.5, 0.0, 0.1])
    traj = plan_task_trajectory(x, x, limits)
    assert traj.duration == 0.0
    t, y, yd, ydd = traj.sample_uniform(1e-3)
    assert t.tolist() == [0.0] and np.allclose(y[0], x.y) and np.allclose(yd[0], x.yd) and np.allclose(ydd[0], x.ydd)


def test_sampling_interface():
    limits = [AxisLimits(1.0, 2.0, 10.0, 100.0), AxisLimits(2.0, 4.0, 20.0, 200.0), AxisLimits(1.5, 3.0, 15.0, 150.0)]
    x0 = TaskState([0.0, 1.0, -1.0], [0.2, 0.0, -0.3], [0.0, 0.5, 0.0])
    x1 = TaskState([1.0, -0.5, 0.3], [0.0, 0.2, 0.1], [0.3, 0.0, 0.0])
    traj = plan_task_trajectory(x0, x1, limits)
    dt = 1e-3
    t, y, yd, ydd = traj.sample_uniform(dt)
    n = len(t)
    assert t[0] == 0.0 and t[-1] == traj.duration and np.allclose(np.diff(t[:-1]), dt)
    assert 0.0 < traj.duration - t[-2] <= dt * (1 + 1e-9)
    assert y.shape == yd.shape == ydd.shape == (n, 3)
    ys, yds, ydds, _ = traj.sample(t)
    assert np.allclose(ys, y, atol=1e-12) and np.allclose(yds, yd, atol=1e-12) and np.allclose(ydds, ydd, atol=1e-12)
    # Scalar, clipped and multi-dimensional times.
    y_mid = traj.sample(0.5 * traj.duration)[0]
    assert y_mid.shape == (3,)
    assert np.allclose(traj.sample(-1.0)[0], x0.y) and np.allclose(traj.sample(traj.duration + 1.0)[0], x1.y)
    assert traj.sample(np.zeros((2, 4)))[0].shape == (2, 4, 3)
    # Every axis agrees with its own profile.
    for i, ax in enumerate(traj.axes):
        p, v, a, _ = ax.evaluate(t)
        assert np.allclose(p, y[:, i], atol=1e-12) and np.allclose(v, yd[:, i], atol=1e-12)
    assert np.array_equal(TaskState.from_vector(x0.as_vector()).as_vector(), x0.as_vector())


# --------------------------------------------------------------------------------------------------
# Near-optimality
# --------------------------------------------------------------------------------------------------

def lp_feasible(T: float, p0, v0, a0, p1, v1, a1, lim: AxisLimits, n: int = 120) -> bool:
    """Is there a piecewise-constant snap on n equal steps reaching the end state within the limits at the steps?"""
    h = T / n
    step = np.array([[1.0, h, h * h / 2, h ** 3 / 6], [0.0, 1.0, h, h * h / 2],
                     [0.0, 0.0, 1.0, h], [0.0, 0.0, 0.0, 1.0]])
    gain = np.array([h ** 4 / 24, h ** 3 / 6, h * h / 2, h]) * lim.s_max
    powers = [np.eye(4)]
    for _ in range(n):
        powers.append(step @ powers[-1])
    free = np.array([P @ np.array([p0, v0, a0, 0.0]) for P in powers])            # (n+1, 4)
    impulse = np.array([P @ gain for P in powers])                                  # response k steps later
    G = np.zeros((n + 1, 4, n))
    for k in range(1, n + 1):
        G[k, :, :k] = impulse[k - 1::-1].T
    rows, rhs = [], []
    for i, bound in ((1, lim.v_max), (2, lim.a_max), (3, lim.j_max)):
        rows += [G[1:, i, :], -G[1:, i, :]]
        rhs += [bound - free[1:, i], bound + free[1:, i]]
    res = linprog(np.zeros(n), A_ub=np.vstack(rows), b_ub=np.concatenate(rhs), A_eq=G[n],
                  b_eq=np.array([p1, v1, a1, 0.0]) - free[n], bounds=[(-1.0, 1.0)] * n, method="highs")
    return res.status == 0


# Measured by this test (seed 5, its 40 cases; `pytest -s test/test_trajectory.py -k optimum` prints them): ratio
# duration / numerical optimum median 1.003, 90th percentile 1.034, maximum 1.343; 47 cases with bisection from
# T / 3: median 1.000, 90th percentile 1.060, maximum 1.348; the 98 cases of trajectory.py's docstring: 90th
# percentile 1.035, maximum 1.54, hence NEAR_OPTIMAL_FACTOR = 1.6 on the worst case. Most durations are optimal
# to the bisection's 1 %; a few with a dominant snap limit are far off. The test asserts the bulk and the worst.
NEAR_OPTIMAL_MEDIAN = 1.01
NEAR_OPTIMAL_P90 = 1.10
NEAR_OPTIMAL_SAMPLES = 40


@pytest.mark.slow
def test_duration_is_close_to_the_numerical_optimum():
    """Against bisection on LP feasibility (a numerical optimum, itself a few % above the true one)."""
    rng = np.random.default_rng(5)
    ratios = []
    while len(ratios) < NEAR_OPTIMAL_SAMPLES:
        lim = random_limits(rng)
        (v0, a0), (v1, a1) = random_state(rng, lim, False), random_state(rng, lim, True)
        p0 = rng.uniform(-3.0, 3.0)
        p1 = p0 + rng.uniform(-1.0, 1.0)
        T = min_time_profile(p0, v0, a0, p1, v1, a1, lim).duration
        if not 0.3 < T < 4.0 or not lp_feasible(1.05 * T, p0, v0, a0, p1, v1, a1, lim):
            continue
        lo, hi = T / NEAR_OPTIMAL_FACTOR, 1.05 * T
        if lp_feasible(lo, p0, v0, a0, p1, v1, a1, lim):
            pytest.fail(f"numerical optimum below T / {NEAR_OPTIMAL_FACTOR}: {(p0, v0, a0, p1, v1, a1, lim)}")
        while hi - lo > 0.01 * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if lp_feasible(mid, p0, v0, a0, p1, v1, a1, lim) else (mid, hi)
        ratios.append(T / hi)
    print("duration / numerical optimum:", np.round(ratios, 3))
    assert max(ratios) <= NEAR_OPTIMAL_FACTOR
    assert np.median(ratios) <= NEAR_OPTIMAL_MEDIAN and np.quantile(ratios, 0.9) <= NEAR_OPTIMAL_P90


def test_duration_respects_rigorous_lower_bounds():
    rng = np.random.default_rng(13)
    for _ in range(1000):
        lim = random_limits(rng)
        (v0, a0), (v1, a1) = random_state(rng, lim, False), random_state(rng, lim, True)
        p0, p1 = rng.uniform(-3.0, 3.0, 2)
        T = min_time_profile(p0, v0, a0, p1, v1, a1, lim).duration
        bound = max(abs(p1 - p0) / lim.v_max, abs(v1 - v0) / lim.a_max, abs(a1 - a0) / lim.j_max)
        assert T >= bound * (1 - 1e-12)


def test_quantized_duration_ends_on_a_sample():
    """With a quantum (the controller period) the duration is a whole number of periods, end state exact."""
    rng = np.random.default_rng(7)
    lim = [AxisLimits(0.6, 1.0, 4.0, 20.0), AxisLimits(1.5, 3.0, 12.0, 60.0)]
    within_one_quantum = 0
    for _ in range(200):
        x0 = TaskState(rng.uniform(-1, 1, 2), rng.uniform(-0.3, 0.3, 2), np.zeros(2))
        x1 = TaskState(rng.uniform(-1, 1, 2), rng.uniform(-0.3, 0.3, 2), np.zeros(2))
        free = plan_task_trajectory(x0, x1, lim)
        quantized = plan_task_trajectory(x0, x1, lim, quantum=1e-3)
        steps = quantized.duration / 1e-3
        assert abs(steps - round(steps)) < 1e-6
        assert quantized.duration >= free.duration - 1e-12
        within_one_quantum += quantized.duration < free.duration + 1e-3 + 1e-9
        y, yd, ydd, _ = quantized.sample(round(steps) * 1e-3)
        assert np.allclose(y, x1.y, atol=1e-9) and np.allclose(yd, x1.yd, atol=1e-9) and np.allclose(ydd, 0, atol=1e-9)
    assert within_one_quantum >= 190   # only a duration gap (module docstring) may push it further
