"""TaskReference.interpolate: the quintic Hermite interpolation the controller node evaluates between the
points of a reference message (pure numpy, no ROS)."""
import numpy as np
import pytest

from aerial_cap_planner.core.planning.task_space import hover_then_move
from aerial_cap_planner.core.control.tasks import TaskReference

P = np.polynomial.polynomial


def quintic_reference(t_samples, rng, m=4):
    """A random quintic per column, sampled with its derivatives at t_samples, and the exact evaluator."""
    coefficients = rng.normal(size=(6, m))

    def evaluate(t, order=0):
        c = coefficients
        for _ in range(order):
            c = P.polyder(c, axis=0)
        return P.polyval(np.asarray(t, dtype=float), c).T

    ref = TaskReference(t_samples, evaluate(t_samples), evaluate(t_samples, 1), evaluate(t_samples, 2))
    return ref, evaluate


def test_exact_for_quintic_polynomials_on_uneven_samples():
    rng = np.random.default_rng(4)
    t = np.cumsum(np.concatenate([[0.3], rng.uniform(0.02, 0.3, size=9)]))
    ref, exact = quintic_reference(t, rng)
    tq = np.linspace(t[0], t[-1], 997)
    y, yd, ydd = ref.interpolate(tq)
    assert np.abs(y - exact(tq)).max() < 1e-11
    assert np.abs(yd - exact(tq, 1)).max() < 1e-9
    assert np.abs(ydd - exact(tq, 2)).max() < 1e-8


def test_scalar_and_array_queries_agree():
    rng = np.random.default_rng(7)
    ref, _ = quintic_reference(np.array([0.0, 0.1, 0.25, 0.4]), rng, m=3)
    tq = np.array([-0.1, 0.0, 0.05, 0.1, 0.2499, 0.25, 0.33, 0.4, 0.5])
    Y, YD, YDD = ref.interpolate(tq)
    for k, tk in enumerate(tq):
        y, yd, ydd = ref.interpolate(float(tk))
        assert y.shape == (3,)
        np.testing.assert_allclose(y, Y[k], atol=1e-13)
        np.testing.assert_allclose(yd, YD[k], atol=1e-11)
        np.testing.assert_allclose(ydd, YDD[k], atol=1e-9)


def test_samples_are_reproduced_and_the_interpolant_is_c2_at_the_knots():
    rng = np.random.default_rng(1)
    t = np.array([0.0, 0.2, 0.5, 0.6, 1.0])
    # Arbitrary (non-polynomial) samples: values, velocities and accelerations unrelated to each other.
    ref = TaskReference(t, rng.normal(size=(5, 2)), rng.normal(size=(5, 2)), rng.normal(size=(5, 2)))
    y, yd, ydd = ref.interpolate(t)
    np.testing.assert_allclose(y, ref.y, atol=1e-12)
    np.testing.assert_allclose(yd, ref.yd, atol=1e-10)
    np.testing.assert_allclose(ydd, ref.ydd, atol=1e-8)
    eps = 1e-7
    for knot in t[1:-1]:
        left, right = ref.interpolate(np.array([knot - eps, knot + eps]))[0]
        assert np.abs(left - right).max() < 1e-5


def test_before_the_start_and_after_the_end_the_reference_rests_at_its_end_values():
    rng = np.random.default_rng(2)
    ref = TaskReference(np.array([0.5, 0.6, 0.7]), rng.normal(size=(3, 3)), rng.normal(size=(3, 3)),
                        rng.normal(size=(3, 3)))
    for t, expected in ((0.0, ref.y[0]), (0.4999, ref.y[0]), (0.7001, ref.y[-1]), (50.0, ref.y[-1])):
        y, yd, ydd = ref.interpolate(t)
        np.testing.assert_array_equal(y, expected)
        assert not yd.any() and not ydd.any()
    # ... and at the first and last sample it is the sample itself (here: moving).
    y, yd, ydd = ref.interpolate(0.7)
    np.testing.assert_allclose(yd, ref.yd[-1], atol=1e-10)
    Y, YD, _ = ref.interpolate(np.array([0.0, 0.7, 9.0]))
    np.testing.assert_array_equal(Y[[0, 2]], ref.y[[0, -1]])
    assert not YD[[0, 2]].any()


def test_a_single_sample_is_held():
    ref = TaskReference(np.array([1.0]), np.array([[1.0, 2.0]]), np.array([[0.5, 0.0]]), np.zeros((1, 2)))
    for t in (0.0, 1.0, 3.0):
        y, yd, _ = ref.interpolate(t)
        np.testing.assert_array_equal(y, [1.0, 2.0])
    assert ref.interpolate(1.0)[1][0] == 0.5 and not ref.interpolate(2.0)[1].any()


def test_a_minimum_jerk_manoeuvre_sampled_at_10_ms_is_recovered_exactly(scenarios):
    """The reference the ROS tests send: hover, minimum-jerk move along the pipe, hold (core TaskSpace)."""
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    loop = ClosedLoop.build(scenarios["pipe"])
    x0 = loop.search_point(scenarios["pipe"].start_tip)
    x1 = x0 + np.array([0.3, 0.2])
    coarse = hover_then_move(loop.task_space, x0, x1, 0.2, 1.5, dt=0.01, settle=0.2)
    fine = hover_then_move(loop.task_space, x0, x1, 0.2, 1.5, dt=0.001, settle=0.2)
    y, yd, ydd = coarse.interpolate(fine.t)
    # Tip position along the axis is a quintic in t; the angle enters through cos/sin (not polynomial):
    # the interpolation error is then O(h^6) of the sampling step.
    assert np.abs(y - fine.y).max() < 1e-9
    assert np.abs(yd - fine.yd).max() < 1e-7
    assert np.abs(ydd - fine.ydd).max() < 1e-5


def test_non_finite_samples_are_refused_by_the_reference_itself():
    with pytest.raises(ValueError, match="NaN"):
        TaskReference(np.array([0.0, 1.0]), np.array([[0.0], [np.nan]]), np.zeros((2, 1)), np.zeros((2, 1)))
