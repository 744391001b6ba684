"""core/control/braking.py: a canceled reference braked to rest along its own path."""
from __future__ import annotations

import numpy as np

from aerial_cap_planner.core.control.braking import BrakingReference
from aerial_cap_planner.core.control.tasks import TaskReference

TIP = slice(0, 3)


def curved_reference() -> TaskReference:
    """A tip moving on a helix (and a fourth, angle-like component), sampled every 10 ms over 2 s."""
    t = np.arange(0.0, 2.0 + 1e-9, 0.01)
    y = np.stack([np.cos(t), np.sin(t), 0.3 * t, 0.5 * t ** 2], axis=1)
    yd = np.stack([-np.sin(t), np.cos(t), 0.3 + 0 * t, t], axis=1)
    ydd = np.stack([-np.cos(t), -np.sin(t), 0 * t, 1.0 + 0 * t], axis=1)
    return TaskReference(t, y, yd, ydd)


def test_at_the_cancel_it_is_the_reference_itself_position_velocity_and_acceleration():
    reference = curved_reference()
    braking = BrakingReference.of(reference, 0.7, TIP, 0.005)
    for got, want in zip(braking.interpolate(0.0), reference.interpolate(0.7)):
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_velocity_and_acceleration_are_the_derivatives_of_the_braked_position():
    braking = BrakingReference.of(curved_reference(), 0.7, TIP, 0.005)
    h = 1e-6
    for t in np.linspace(0.01, braking.duration - 0.01, 7):
        (y0, v0, _), (y1, v1, _) = braking.interpolate(t - h), braking.interpolate(t + h)
        _, v, a = braking.interpolate(t)
        np.testing.assert_allclose((y1 - y0) / (2 * h), v, atol=1e-6)
        np.testing.assert_allclose((v1 - v0) / (2 * h), a, atol=1e-6)


def test_it_rests_on_the_path_halfway_through_the_braking_time_and_stays():
    reference = curved_reference()
    braking = BrakingReference.of(reference, 0.7, TIP, 0.005)
    rest = reference.interpolate(0.7 + braking.duration / 2)[0]
    for t in (braking.duration, braking.duration + 0.5, 10.0):
        y, v, a = braking.interpolate(t)
        np.testing.assert_allclose(y, rest, atol=1e-12)
        assert not v.any() and not a.any()


def test_every_braked_position_is_a_point_of_the_reference_between_the_cancel_and_the_rest():
    reference = curved_reference()
    braking = BrakingReference.of(reference, 0.7, TIP, 0.005)
    path = reference.interpolate(np.linspace(0.7, braking.rest_time, 2001))[0]
    for t in np.linspace(0.0, braking.duration, 50):
        y = braking.interpolate(t)[0]
        assert np.min(np.linalg.norm(path - y, axis=1)) < 1e-3


def test_the_peak_tip_deceleration_is_the_one_asked_for():
    t = np.arange(0.0, 3.0 + 1e-9, 0.01)        # a straight line at 0.5 m/s
    y = np.stack([0.5 * t, 0 * t, 0 * t], axis=1)
    reference = TaskReference(t, y, np.tile([0.5, 0.0, 0.0], (t.shape[0], 1)), np.zeros_like(y))
    braking = BrakingReference.of(reference, 1.0, TIP, 0.005, deceleration=2.0)
    assert abs(braking.duration - 1.5 * 0.5 / 2.0) < 1e-12
    accelerations = [braking.interpolate(s)[2][0] for s in np.linspace(0.0, braking.duration, 1001)]
    assert abs(min(accelerations) + 2.0) < 1e-9 and max(accelerations) <= 1e-12
    np.testing.assert_allclose(braking.interpolate(braking.duration)[0], [0.5 + 0.5 * braking.duration / 2, 0, 0])


def test_a_reference_at_rest_at_the_cancel_is_held_at_once():
    reference = curved_reference()
    for start in (-1.0, 5.0):                       # before its start, after its end
        braking = BrakingReference.of(reference, start, TIP, 0.005)
        assert braking.duration == 0.005
        held = reference.y[0] if start < 0 else reference.y[-1]
        for t in (0.0, 0.003, 1.0):
            y, v, a = braking.interpolate(t)
            np.testing.assert_allclose(y, held)
            assert not v.any() and not a.any()
