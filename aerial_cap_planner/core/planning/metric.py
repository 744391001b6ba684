"""Approximate quasi-metric in the task state space (paper Sec. VI-B, after Boeuf et al. [17]).

The paper does not extend every vertex towards a sample; it picks the vertex with the smallest
"approximate quasi-metric" of [17]: a closed-form approximation of the duration of the local trajectory
the steering method would produce. Here that is an estimate of the duration `trajectory.plan_task_trajectory`
gives from x0 to x1: the maximum over the axes of an estimate of each axis' minimum time (the axes are
synchronized on the slowest one). It is not symmetric (a quasi-metric): start and end play different roles.

Per axis, with limits (V, A, J, S) and tau the duration of the acceleration change 0 -> A, the estimate
follows the structure of the generator (trajectory module docstring) with simplified velocity changes:

1. The start acceleration a0 is brought to 0 first and the end acceleration a1 built last, by the fastest
   acceleration changes: exact durations t0, t1, velocities c0 = v0 + a0 t0/2, c1 = v1 - a1 t1/2 (the
   cusps of the generator) and distances t (v + kappa (c - v)), kappa = 0.69 (17/24 for a triangular jerk
   pulse, 2/3 for a long one).
2. The remaining distance D is compared with the distance (c0 + c1)/2 T_s(|c1 - c0|) of the direct velocity
   change, T_s being the duration of a symmetric snap-limited velocity change (the maximum of its three
   regimes, within 5 %). This decides whether the velocity peak lies above or below the cusps: it is where
   jerk and snap limits differ most from a double integrator (a short move at speed may need reversing).
3. The peak velocity v_p follows from a double integrator whose velocity changes dv take |dv|/A + K tau
   and cover their mean velocity times that: a quadratic in v_p. Above V the axis cruises at V.

The axis estimate is t0 + t1 + |v_p - c0|/A + |v_p - c1|/A + 2 K tau + t_cruise; the metric is exactly 0
when x0 = x1 (wrapped axes: up to multiples of 2 pi, as in the generator). K = 0.3 was chosen on random
samples. Spearman rank correlation with the generator's synchronized duration (3 axes, 1000-1500 random
pairs, states uniform within the admissible limits): 0.99 with limits shared by all pairs and 0.97 with
random limits for positions uniform in +-3 m; 0.92 and 0.96 for short moves (+-5 cm .. +-1 m), where the
generator's duration jumps wherever a move at speed becomes too short to be made without reversing.
Cost: one compiled pass over the tree (numba), scalar arithmetic per vertex and axis.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numba import njit

from aerial_cap_planner.core.planning.trajectory import AxisLimits

_RAMP_OVERHEAD = 0.3     # K: fraction of tau charged per velocity change by the double-integrator model


@dataclass(frozen=True)
class LimitsArray:
    """The limits of m axes as arrays of shape (m,), caching the metric's per-axis constants."""

    v_max: np.ndarray
    a_max: np.ndarray
    j_max: np.ndarray
    s_max: np.ndarray

    def __post_init__(self) -> None:
        for name in ("v_max", "a_max", "j_max", "s_max"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))

    @staticmethod
    def of(limits: "Sequence[AxisLimits] | LimitsArray") -> "LimitsArray":
        if isinstance(limits, LimitsArray):
            return limits
        return LimitsArray(*(np.array([getattr(lim, name) for lim in limits], dtype=float)
                             for name in ("v_max", "a_max", "j_max", "s_max")))

    @property
    def dim(self) -> int:
        return self.v_max.shape[0]

    @functools.cached_property
    def constants(self) -> np.ndarray:
        """(m, 9) per-axis constants of the estimate: V, A, C = J^2/S, 1/J, 2/sqrt(S), (1/2S)^(1/3), J/S,
        tau (the duration of the acceleration change 0 -> A) and K tau."""
        V, A, J, S = self.v_max, self.a_max, self.j_max, self.s_max
        C, inv_J, two_over_sqrtS = J * J / S, 1.0 / J, 2.0 / np.sqrt(S)
        tau = two_over_sqrtS * np.sqrt(np.minimum(A, C)) + np.maximum(A - C, 0.0) * inv_J
        return np.stack([V, A, C, inv_J, two_over_sqrtS, np.cbrt(0.5 / S), J / S, tau, _RAMP_OVERHEAD * tau], axis=1)


@njit(cache=True)
def _pulse_time(d, C, inv_J, two_over_sqrtS):
    """Duration of the fastest acceleration change of size d >= 0: 2 sqrt(d/S) if d <= C, else d/J + J/S."""
    return two_over_sqrtS * math.sqrt(min(d, C)) + max(d - C, 0.0) * inv_J


@njit(cache=True)
def _symmetric_change_time(dv, A, inv_J, cbrt_inv_2S, J_S, full_pulse):
    """Duration of the fastest velocity change dv >= 0 with zero acceleration at both ends, within 5 %.

    The maximum of its regimes: two snap-limited triangles 4 (dv / 2S)^(1/3), jerk-saturated pulses
    2 sqrt(dv / J) + J/S (their asymptote) and the held acceleration tau + dv / A (exact).
    """
    jerk_limited = 2.0 * math.sqrt(dv * inv_J) + J_S
    return max(4.0 * cbrt_inv_2S * np.cbrt(dv), jerk_limited, full_pulse + dv / A)


@njit(cache=True)
def _axis_estimate(p0, v0, a0, p1, v1, a1, k, i):
    """Estimated minimum time of axis i (module docstring); k = LimitsArray.constants."""
    V, A, C, inv_J, two_over_sqrtS = k[i, 0], k[i, 1], k[i, 2], k[i, 3], k[i, 4]
    cbrt_inv_2S, J_S, full_pulse, ktau = k[i, 5], k[i, 6], k[i, 7], k[i, 8]
    # 1. Acceleration to 0 at the start and from 0 at the end. The mean velocity of a fastest change
    #    a -> 0 from v is v + kappa (c - v), kappa = 17/24 for a triangular jerk pulse, 2/3 for a long one.
    t0 = _pulse_time(abs(a0), C, inv_J, two_over_sqrtS)
    t1 = _pulse_time(abs(a1), C, inv_J, two_over_sqrtS)
    dv0, dv1 = 0.5 * a0 * t0, 0.5 * a1 * t1
    c0, c1 = v0 + dv0, v1 - dv1
    D = (p1 - t1 * (v1 - 0.69 * dv1)) - p0 - t0 * (v0 + 0.69 * dv0)
    # 2. Direction sg of the velocity peak from the distance of the direct change c0 -> c1.
    gap = abs(c1 - c0)
    sg = 1.0 if D >= 0.5 * (c0 + c1) * _symmetric_change_time(gap, A, inv_J, cbrt_inv_2S, J_S, full_pulse) else -1.0
    # 3. Mirrored peak w = sg v_p >= u0, u1: w^2 / A + K tau w + K tau (u0 + u1)/2 - (u0^2 + u1^2)/(2 A) = sg D.
    half_sum = 0.5 * sg * (c0 + c1)
    mean_sq = 0.5 * (c0 * c0 + c1 * c1)
    excess = sg * D - ktau * half_sum
    ktau_A = ktau * A
    w = 0.5 * (math.sqrt(max(ktau_A * ktau_A + 4.0 * (mean_sq + A * excess), 0.0)) - ktau_A)
    w = min(max(w, half_sum + 0.5 * gap), V)                          # max(u0, u1) <= w <= V
    cruise = max(excess - (w * w - mean_sq) / A - ktau * w, 0.0) / V
    return (t0 + t1) + 2.0 * ((w - half_sum) / A + ktau) + cruise


@njit(cache=True)
def _row_estimate(X0, r, columns, x1, constants, wrap, cutoff):
    """max over axes of _axis_estimate from row r of X0 to x1; stops early (returning a value > cutoff) once
    an axis exceeds `cutoff` and the states are known to differ."""
    m = x1.shape[0] // 3
    two_pi = 2.0 * math.pi
    equal = True
    worst = 0.0
    for i in range(m):
        p0, v0, a0 = X0[r, columns[i]], X0[r, columns[m + i]], X0[r, columns[2 * m + i]]
        p1, v1, a1 = x1[i], x1[m + i], x1[2 * m + i]
        if wrap[i]:
            # As the generator: a wrapped target is replaced by its equivalent nearest to the start.
            d = p1 - p0
            delta = d - two_pi * np.round(d / two_pi)
            roundoff = 8.0 * 2.220446049250313e-16 * (abs(p0) + abs(p1) + two_pi)
            p1 = p0 + (0.0 if abs(delta) <= roundoff else delta)
        if p0 != p1 or v0 != v1 or a0 != a1:
            equal = False
        worst = max(worst, _axis_estimate(p0, v0, a0, p1, v1, a1, constants, i))
        # Not before a difference is known: equal states are 0 whatever an axis' estimate says.
        if worst > cutoff and not equal:
            return worst
    # Equal states are connected by the zero-duration trajectory.
    return 0.0 if equal else worst


@njit(cache=True)
def _estimates(X0, columns, x1, constants, wrap):
    """max over axes of _axis_estimate for every row of X0 (columns select [y, yd, ydd] of the m axes)."""
    out = np.zeros(X0.shape[0])
    for r in range(X0.shape[0]):
        out[r] = _row_estimate(X0, r, columns, x1, constants, wrap, np.inf)
    return out


# Lower bounds of the estimate that prune the nearest-vertex scan. Velocity: every axis estimate contains
# t0 + t1 + |c1 - c0| / A >= |v1 - v0| / A when |a| <= A (c = v -+ a t / 2) and the two ramp overheads 2 K tau,
# so |v1 - v0| / A + 2 K tau bounds it (worst estimate / bound 1.005 over 2 million random pairs of admissible
# states, 2-4 axes, random limits; equal states, whose estimate is 0, are the best row anyway). Distance:
# |p1 - p0| / V is what any trajectory within the velocity limit needs, but the estimate undercuts it slightly
# when the end accelerations are large (worst ratio 0.93 over 4 million random pairs of admissible states, 2-4
# axes, moves of 5 cm to 3 m): it enters scaled by DISTANCE_BOUND_SCALE. test_metric checks the pruned search
# against the full scan.
DISTANCE_BOUND_SCALE = 0.8


@njit(cache=True)
def _row_bound(X0, r, columns, x1, constants, wrap, distance_scale):
    """Lower bound of the estimate from row r of X0 to x1: max over the axes of the velocity-change and the
    (scaled) distance bounds above."""
    m = x1.shape[0] // 3
    two_pi = 2.0 * math.pi
    b = 0.0
    for i in range(m):
        d = x1[i] - X0[r, columns[i]]
        if wrap[i]:
            d = d - two_pi * np.round(d / two_pi)
        b = max(b, distance_scale * abs(d) / constants[i, 0],
                abs(x1[m + i] - X0[r, columns[m + i]]) / constants[i, 1] + 2.0 * constants[i, 8])
    return b


@njit(cache=True)
def pruned_nearest(X0, rows, columns, x1, constants, wrap, distance_scale):
    """Of the rows `rows` of X0, the one with the smallest estimate to x1 (the first of equal ones), its estimate
    and the number of rows whose estimate was computed: a row is skipped when its lower bound (velocity change / A,
    distance / V scaled) already exceeds the best estimate found (the row with the smallest bound is evaluated
    first)."""
    n = rows.shape[0]
    bound = np.zeros(n)
    first = 0
    for j in range(n):
        bound[j] = _row_bound(X0, rows[j], columns, x1, constants, wrap, distance_scale)
        if bound[j] < bound[first]:
            first = j
    best_row = rows[first]
    best = _row_estimate(X0, best_row, columns, x1, constants, wrap, np.inf)
    evaluated = 1
    for j in range(n):
        if j == first or bound[j] > best:
            continue
        r = rows[j]
        value = _row_estimate(X0, r, columns, x1, constants, wrap, best)
        evaluated += 1
        if value < best or (value == best and r < best_row):
            best, best_row = value, r
    return best_row, best, evaluated


def nearest(X0: np.ndarray, x1: np.ndarray, limits, wrap=None, columns=None) -> tuple[int, int]:
    """argmin of quasi_metric_many(X0, x1, ...) (the first of equal ones) without computing every estimate,
    and how many were computed."""
    lim = LimitsArray.of(limits)
    m = lim.dim
    columns = np.arange(3 * m) if columns is None else np.asarray(columns, dtype=np.int64)
    mask = np.zeros(m, dtype=np.bool_) if wrap is None else np.asarray(wrap, dtype=np.bool_).reshape(-1)
    x1 = np.asarray(x1, dtype=float).reshape(-1)
    if X0.shape[0] == 0:
        raise ValueError("nearest: X0 has no rows")
    row, _, evaluated = pruned_nearest(np.asarray(X0, dtype=float), np.arange(X0.shape[0]), columns, x1,
                                       lim.constants, mask, DISTANCE_BOUND_SCALE)
    return int(row), int(evaluated)


def quasi_metric_many(X0: np.ndarray, x1: np.ndarray, limits, wrap=None, columns=None) -> np.ndarray:
    """Estimated trajectory durations from every row of X0 to x1 (3m,), layout [y, yd, ydd].

    X0 is (N, 3m), or wider with `columns` (3m indices) selecting the [y, yd, ydd] entries of the m axes,
    which spares the planner a copy of its tree.
    """
    lim = LimitsArray.of(limits)
    m = lim.dim
    X0 = np.asarray(X0, dtype=float)
    x1 = np.asarray(x1, dtype=float).reshape(-1)
    columns = np.arange(3 * m) if columns is None else np.asarray(columns, dtype=np.int64)
    if X0.ndim != 2 or columns.shape[0] != 3 * m or x1.shape[0] != 3 * m or (
            columns.size and columns.max() >= X0.shape[1]):
        raise ValueError(f"quasi_metric_many: expected X0 of shape (N, {3 * m}) and x1 of shape ({3 * m},)")
    mask = np.zeros(m, dtype=np.bool_) if wrap is None else np.asarray(wrap, dtype=np.bool_).reshape(-1)
    if mask.shape[0] != m:
        raise ValueError("wrap must have one entry per task axis")
    return _estimates(X0, columns, x1, lim.constants, mask)


def quasi_metric(x0: np.ndarray, x1: np.ndarray, limits, wrap=None) -> float:
    """Estimated trajectory duration from x0 to x1 (both (3m,), layout [y, yd, ydd])."""
    return float(quasi_metric_many(np.asarray(x0, dtype=float).reshape(1, -1), x1, limits, wrap)[0])
