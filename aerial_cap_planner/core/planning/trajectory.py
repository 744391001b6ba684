"""Snap-limited, near-minimum-time local trajectories in the task space (paper Sec. VI-A, step 1).

The steering method of the planner first computes a desired task trajectory x_y^d(t) between two task
states with the minimum-time trajectory generator of [17] (Boeuf, Cortes, Alami, Simeon, IROS 2015),
continuous and derivable up to the 4th order within the task-space bounds. Every task axis is a 4th-order
spline whose snap is bang-zero-bang (jerk continuous; velocity, acceleration and jerk within bounds); the axes
are planned independently (`min_time_profile`, `profile_with_duration`) and synchronized on the slowest
one (`plan_task_trajectory`). A task state is x = (y, yd, ydd); the jerk is zero at both ends. Inadmissible
start or end states raise `TrajectoryInfeasible`.

The construction (phases, the minimum-time and fixed-duration searches, admissibility, the measured
optimality that NEAR_OPTIMAL_FACTOR bounds, the cost) is derived in docs/trajectory_generator.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

_EPS = np.finfo(float).eps
_ADMISSIBLE_RTOL = 1e-9      # relative round-off accepted (and clamped) on start/end states
_DURATION_RTOL = 1e-12       # durations this close are equal

NEAR_OPTIMAL_FACTOR = 1.6    # bound on duration / numerical optimum (docs/trajectory_generator.md), asserted by tests


class TrajectoryInfeasible(ValueError):
    """A start or end state makes a limit violation unavoidable, or no synchronized duration exists."""


@dataclass(frozen=True)
class AxisLimits:
    """Bounds on the velocity, acceleration, jerk and snap of one task axis (all > 0)."""

    v_max: float
    a_max: float
    j_max: float
    s_max: float

    def __post_init__(self) -> None:
        for name in ("v_max", "a_max", "j_max", "s_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"AxisLimits.{name} must be finite and > 0, got {value!r}")


@dataclass(frozen=True)
class TaskState:
    """Task position, velocity and acceleration, arrays of shape (m,)."""

    y: np.ndarray
    yd: np.ndarray
    ydd: np.ndarray

    def __post_init__(self) -> None:
        arrays = [np.array(v, dtype=float).reshape(-1) for v in (self.y, self.yd, self.ydd)]
        if not (arrays[0].shape == arrays[1].shape == arrays[2].shape):
            raise ValueError("TaskState: y, yd and ydd must have the same length")
        for name, value in zip(("y", "yd", "ydd"), arrays):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def dim(self) -> int:
        return self.y.shape[0]

    def as_vector(self) -> np.ndarray:
        """[y, yd, ydd], shape (3m,)."""
        return np.concatenate([self.y, self.yd, self.ydd])

    @staticmethod
    def from_vector(x) -> "TaskState":
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape[0] % 3:
            raise ValueError("TaskState.from_vector: length must be a multiple of 3")
        m = x.shape[0] // 3
        return TaskState(x[:m], x[m:2 * m], x[2 * m:])


# ----------------------------------------------------------------------------------------------------
# Phase kinematics. `_Lim` caches the limits as floats; the hot loops below use only scalar math.
# ----------------------------------------------------------------------------------------------------

class _Lim(NamedTuple):
    V: float
    A: float
    J: float
    S: float
    C: float        # J^2 / S: the smallest acceleration change whose jerk pulse reaches J
    sqrtS: float

    @staticmethod
    def of(lim: AxisLimits) -> "_Lim":
        V, A, J, S = float(lim.v_max), float(lim.a_max), float(lim.j_max), float(lim.s_max)
        return _Lim(V, A, J, S, J * J / S, math.sqrt(S))


def _jerk_pulse(d: float, L: _Lim) -> tuple[float, float]:
    """Snap-ramp time tau and jerk-hold time h of an acceleration change of size d >= 0."""
    if d >= L.C:
        tau = L.J / L.S
        return tau, d / L.J - tau
    return math.sqrt(d / L.S), 0.0


def _accel_change_time(d: float, L: _Lim) -> float:
    """Duration of the fastest acceleration change of size d >= 0 (jerk 0 at both ends)."""
    return d / L.J + L.J / L.S if d >= L.C else 2.0 * math.sqrt(d / L.S)


def _velocity_gain(ap: float, b0: float, b1: float, L: _Lim) -> float:
    """Velocity change of b0 -> ap -> b1 without hold."""
    return (0.5 * (b0 + ap) * _accel_change_time(abs(ap - b0), L)
            + 0.5 * (ap + b1) * _accel_change_time(abs(b1 - ap), L))


def _gain_and_slope(u: float, lo: float, oth: float, L: _Lim) -> tuple[float, float]:
    """Velocity gain of oth/lo -> ap -> lo/oth at ap = lo + u^2 <= lo + C, and its derivative in u.

    The pulse at the `lo` end is a triangle (ap - lo < C); the other one may saturate.
    """
    ap = lo + u * u
    g_lo = (lo + ap) * u / L.sqrtS
    s_lo = (2.0 * u * u + lo + ap) / L.sqrtS
    if oth == lo:
        return 2.0 * g_lo, 2.0 * s_lo
    d = ap - oth
    if d >= L.C:
        t = d / L.J + L.J / L.S
        return g_lo + 0.5 * (oth + ap) * t, s_lo + u * (t + (oth + ap) / L.J)
    q = math.sqrt(d / L.S)
    return g_lo + (oth + ap) * q, s_lo + 2.0 * u * (q + (oth + ap) / (2.0 * L.S * q))


class _UpwardChange:
    """Velocity changes b0 -> ap >= lo = max(b0, b1), hold, ap -> b1, with min(b0, b1) <= 0 = one of them.

    The gain is then increasing and convex in u = sqrt(ap - lo). The thresholds between its closed-form
    cases depend only on (b0, b1), so they are computed once per axis problem.
    """

    __slots__ = ("L", "lo", "oth", "gain_lo", "gain_A", "gain_sat", "k_sat", "gain_far", "u_hi")

    def __init__(self, b0: float, b1: float, L: _Lim):
        self.L = L
        lo, oth = max(b0, b1), min(b0, b1)
        self.lo, self.oth = lo, oth
        self.gain_lo = _velocity_gain(lo, b0, b1, L)          # the direct change b0 -> b1
        self.gain_A = _velocity_gain(L.A, b0, b1, L)
        # Both pulses saturate for ap >= lo + C: gain = (ap^2 + C ap) / J - k_sat.
        self.gain_sat = _velocity_gain(lo + L.C, b0, b1, L) if lo + L.C < L.A else math.inf
        self.k_sat = (b0 * b0 + b1 * b1) / (2.0 * L.J) - (b0 + b1) * L.J / (2.0 * L.S)
        # Near end 0, far end oth < 0: the far pulse saturates for ap >= oth + C.
        x = oth + L.C
        if lo != 0.0 or oth == 0.0:
            self.gain_far = math.inf
            self.u_hi = math.sqrt(min(lo + L.C, L.A) - lo)
        else:
            self.gain_far = _velocity_gain(x, b0, b1, L) if x > 0.0 else -math.inf
            self.u_hi = math.sqrt(min(max(x, 0.0), L.A))

    def peak(self, dv: float) -> tuple[float, float]:
        """Peak acceleration and hold time for the velocity change dv >= gain_lo."""
        L = self.L
        if dv >= self.gain_A:                              # acceleration limit reached: hold at A
            return L.A, (dv - self.gain_A) / L.A
        if dv >= self.gain_sat:                            # ap^2 + C ap - q = 0, q = J (dv + k_sat) (stable root)
            q = L.J * (dv + self.k_sat)
            return 2.0 * q / (L.C + math.sqrt(L.C * L.C + 4.0 * q)), 0.0
        lo, oth = self.lo, self.oth
        if lo == 0.0 and oth == 0.0:                       # two triangles from/to 0: 2 ap^(3/2) / sqrt(S) = dv
            return (0.5 * dv * L.sqrtS) ** (2.0 / 3.0), 0.0
        if dv >= self.gain_far:
            # Near triangle from/to 0, far pulse saturated: (u^2 + sqrt(C) u)^2 = 2 J dv + oth^2 - oth C.
            r = math.sqrt(max(2.0 * L.J * dv + oth * oth - oth * L.C, 0.0))
            u = 2.0 * r / (math.sqrt(L.C) + math.sqrt(L.C + 4.0 * r))
            return min(u * u, L.A), 0.0
        # Start Newton at an upper bound of the root from lower bounds of the gain over the direct change:
        # lo > 0: (2 u^3 + 2 lo u) / sqrt(S);
        # lo = 0 > oth: (4/3) u^3 / sqrt(S) and (u^3 + sqrt(-oth) u^2 / 2) / sqrt(S).
        excess = (dv - self.gain_lo) * L.sqrtS
        if lo > 0.0:
            u_hi = min(self.u_hi, (0.5 * excess) ** (1.0 / 3.0), 0.5 * excess / lo)
        else:
            u_hi = min(self.u_hi, (0.75 * excess) ** (1.0 / 3.0), math.sqrt(2.0 * excess / math.sqrt(-oth)))
        return lo + _newton_from_right(dv, lo, oth, u_hi, L) ** 2, 0.0


def _newton_from_right(target: float, lo: float, oth: float, u_hi: float, L: _Lim) -> float:
    """Root of the increasing convex gain(u) - target on [0, u_hi]; Newton from u_hi never overshoots."""
    u = u_hi
    for _ in range(60):
        g, s = _gain_and_slope(u, lo, oth, L)
        if s <= 0.0:
            break
        u_new = max(u - (g - target) / s, 0.0)
        if u - u_new <= 4.0 * _EPS * u_hi:
            return u_new
        u = u_new
    return u


class _VelocityChange:
    """Fastest velocity change from acceleration b0 to b1 (one of them 0): b0 -> ap, hold, ap -> b1.

    The peak lies above max(b0, b1) when the change exceeds that of the direct transition b0 -> b1, below
    min(b0, b1) otherwise (the mirror image, handled by negating accelerations and velocities).
    """

    __slots__ = ("b0", "b1", "L", "_up", "_down")

    def __init__(self, b0: float, b1: float, L: _Lim):
        self.b0, self.b1, self.L = b0, b1, L
        self._up, self._down = _UpwardChange(b0, b1, L), _UpwardChange(-b0, -b1, L)

    def peak(self, dv: float) -> tuple[float, float]:
        if dv >= self._up.gain_lo:
            return self._up.peak(dv)
        ap, hold = self._down.peak(-dv)
        return -ap, hold

    def kinematics(self, v: float, ap: float, hold: float) -> tuple[float, float]:
        """Duration and distance of b0 -> ap, hold, ap -> b1 starting at velocity v."""
        t0, x0 = _accel_change(v, self.b0, ap - self.b0, self.L)
        va = v + 0.5 * (self.b0 + ap) * t0
        t1, x1 = _accel_change(va + ap * hold, ap, self.b1 - ap, self.L)
        return t0 + hold + t1, x0 + (va + 0.5 * ap * hold) * hold + x1


def _accel_change(v: float, a: float, d: float, L: _Lim) -> tuple[float, float]:
    """Duration and distance of the fastest acceleration change a -> a + d from velocity v.

    With the symmetric jerk pulse j(t) (ramps tau, hold h, T = 2 tau + h): distance =
    v T + a T^2/2 + int_0^T (T - t)^2/2 j(t) dt = v T + (a/2 + d/8) T^2 + M2/2, where
    M2 = d / (tau + h) (h^3/12 + h^2 tau/4 + h tau^2/3 + tau^3/6) is the second moment of j about T/2.
    The velocity gained is (a + (a + d))/2 T.
    """
    if d == 0.0:
        return 0.0, 0.0
    tau, h = _jerk_pulse(abs(d), L)
    T = 2.0 * tau + h
    m2 = d / (tau + h) * (((h / 12.0 + tau / 4.0) * h + tau * tau / 3.0) * h + tau * tau * tau / 6.0)
    return T, v * T + (0.5 * a + 0.125 * d) * T * T + 0.5 * m2


def admissible_velocity_range(a: float, lim: AxisLimits, at_end: bool = False) -> tuple[float, float]:
    """Velocities v for which (v, a) can start (or, at_end, end) a feasible profile; empty if |a| > a_max."""
    L = _Lim.of(lim)
    if abs(a) > L.A:
        return (math.inf, -math.inf)
    shift = 0.5 * a * _accel_change_time(abs(a), L)
    if at_end:
        shift = -shift
    return (max(-L.V, -L.V - shift), min(L.V, L.V - shift))


def _clamped_state(v: float, a: float, L: _Lim, at_end: bool, what: str) -> tuple[float, float]:
    """Check admissibility (module docstring), clamping round-off; raise TrajectoryInfeasible otherwise."""
    tol_v, tol_a = _ADMISSIBLE_RTOL * L.V, _ADMISSIBLE_RTOL * L.A
    if not (math.isfinite(v) and math.isfinite(a)) or abs(a) > L.A + tol_a or abs(v) > L.V + tol_v:
        raise TrajectoryInfeasible(f"{what}: (v={v!r}, a={a!r}) exceeds v_max={L.V} or a_max={L.A}")
    a = min(max(a, -L.A), L.A)
    shift = 0.5 * a * _accel_change_time(abs(a), L)
    if at_end:
        shift = -shift
    if abs(v + shift) > L.V + tol_v:
        raise TrajectoryInfeasible(
            f"{what}: (v={v!r}, a={a!r}) makes exceeding v_max={L.V} unavoidable "
            f"(the fastest return of the acceleration to 0 reaches v={v + shift!r})")
    v = min(max(v, -L.V - shift), L.V - shift)
    return min(max(v, -L.V), L.V), a


# ----------------------------------------------------------------------------------------------------
# One axis: the (v_p, t_c) family and its minimum-time / fixed-duration members.
# ----------------------------------------------------------------------------------------------------

class _Plan(NamedTuple):
    """Profile parameters: velocity change to (vp, 0), cruise tc, velocity change to (v1, a1)."""
    vp: float
    tc: float
    ap0: float
    h0: float
    ap1: float
    h1: float
    duration: float


class _Eval(NamedTuple):
    """The two velocity changes through (vp, 0)."""
    distance: float     # D(vp): distance of both velocity changes
    time: float         # T(vp): their duration
    ap0: float
    h0: float
    ap1: float
    h1: float


def _brent(f, a: float, b: float, fa: float, fb: float, xtol: float) -> tuple[float, float, float, float]:
    """Brent-Dekker root of f on [a, b] (fa fb <= 0): (x, f(x), x', f(x')) with f(x) f(x') <= 0, |x - x'| small.

    With a discontinuous f the pair brackets the jump, which callers use to detect the end of a branch.
    """
    if fa == 0.0:
        return a, fa, a, fa
    if fb == 0.0:
        return b, fb, b, fb
    c, fc = a, fa
    d = e = b - a
    for _ in range(200):
        if (fb > 0.0) == (fc > 0.0):
            c, fc = a, fa
            d = e = b - a
        if abs(fc) < abs(fb):
            a, b, c = b, c, b
            fa, fb, fc = fb, fc, fb
        tol = 2.0 * _EPS * abs(b) + 0.5 * xtol
        m = 0.5 * (c - b)
        if abs(m) <= tol or fb == 0.0:
            break
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:
                p, q = 2.0 * m * s, 1.0 - s
            else:
                q, r = fa / fc, fb / fc
                p = s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0))
                q = (q - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0.0:
                q = -q
            else:
                p = -p
            if 2.0 * p < min(3.0 * m * q - abs(tol * q), abs(e * q)):
                e, d = d, p / q
            else:
                d = e = m
        else:
            d = e = m
        a, fa = b, fb
        b += d if abs(d) > tol else math.copysign(tol, m)
        fb = f(b)
    return b, fb, c, fc


class _AxisProblem:
    """p0, v0, a0 -> p1, v1, a1 for one axis; evaluates the family and picks members."""

    def __init__(self, p0: float, v0: float, a0: float, p1: float, v1: float, a1: float, lim: AxisLimits):
        self.L = L = _Lim.of(lim)
        for name, value in (("p0", p0), ("p1", p1)):
            if not math.isfinite(value):
                raise TrajectoryInfeasible(f"{name}={value!r} is not finite")
        self.v0, self.a0 = _clamped_state(float(v0), float(a0), L, False, "start state")
        self.v1, self.a1 = _clamped_state(float(v1), float(a1), L, True, "end state")
        self.p0, self.p1 = float(p0), float(p1)
        self.target = self.p1 - self.p0
        # Cusps of T(vp): the velocities reached by the direct acceleration changes a0 -> 0 and 0 -> a1.
        self.cusp0 = self.v0 + 0.5 * self.a0 * _accel_change_time(abs(self.a0), L)
        self.cusp1 = self.v1 - 0.5 * self.a1 * _accel_change_time(abs(self.a1), L)
        self._first = _VelocityChange(self.a0, 0.0, L)      # (v0, a0) -> (vp, 0)
        self._second = _VelocityChange(0.0, self.a1, L)     # (vp, 0) -> (v1, a1)
        self._cache: dict[float, _Eval] = {}

    @property
    def stationary(self) -> bool:
        """Start and end states are equal: the zero-duration profile connects them."""
        return self.p0 == self.p1 and self.v0 == self.v1 and self.a0 == self.a1

    def evaluate(self, vp: float) -> _Eval:
        """The two velocity changes through (vp, 0): distance D(vp), duration T(vp) and their peaks."""
        cached = self._cache.get(vp)
        if cached is not None:
            return cached
        ap0, h0 = self._first.peak(vp - self.v0)
        ap1, h1 = self._second.peak(self.v1 - vp)
        t0, x0 = self._first.kinematics(self.v0, ap0, h0)
        t1, x1 = self._second.kinematics(vp, ap1, h1)
        result = self._cache[vp] = _Eval(x0 + x1, t0 + t1, ap0, h0, ap1, h1)
        return result

    @staticmethod
    def _plan(vp: float, e: _Eval, tc: float) -> _Plan:
        return _Plan(vp, tc, e.ap0, e.h0, e.ap1, e.h1, e.time + tc)

    # -- minimum time ------------------------------------------------------------------------------

    def _root_from_cusp(self, cusp: float, far: float) -> _Plan:
        """Root of D(vp) = target between a cusp and `far` (sign change known), in z: vp = cusp + (far - cusp) z^3."""
        span, target = far - cusp, self.target

        def residual(z: float) -> float:
            return self.evaluate(cusp + span * z * z * z).distance - target

        f0 = self.evaluate(cusp).distance - target
        f1 = self.evaluate(far).distance - target
        z, _, _, _ = _brent(residual, 0.0, 1.0, f0, f1, 1e-15)
        vp = cusp + span * z * z * z
        return self._plan(vp, self.evaluate(vp), 0.0)

    def min_time(self) -> _Plan:
        """Fastest member: the fastest root of D(vp) = target next to a cusp, or cruising at +-V.

        D(-V) <= D(c_lo) and D(V) >= D(c_hi) (up to the height of a bump at a cusp on the boundary), so
        -V and V are only evaluated when the target lies beyond the cusps' distances.
        """
        V, target = self.L.V, self.target
        c_lo, c_hi = sorted((self.cusp0, self.cusp1))
        d_lo, d_hi = self.evaluate(c_lo).distance, self.evaluate(c_hi).distance
        candidates = []
        if target <= d_lo:
            e_neg = self.evaluate(-V)
            if target <= e_neg.distance:
                candidates.append(self._plan(-V, e_neg, (e_neg.distance - target) / V))
            else:
                candidates.append(self._root_from_cusp(c_lo, -V))
        if target >= d_hi:
            e_pos = self.evaluate(V)
            if target >= e_pos.distance:
                candidates.append(self._plan(V, e_pos, (target - e_pos.distance) / V))
            else:
                candidates.append(self._root_from_cusp(c_hi, V))
        if not candidates:                              # between the cusps' distances
            candidates.append(self._root_from_cusp(c_lo, c_hi))
        return min(candidates, key=lambda plan: plan.duration)

    # -- fixed duration ----------------------------------------------------------------------------

    def _cruise_time(self, vp: float, e: _Eval) -> float:
        """t_c that closes the distance at cruise velocity vp (negative: infeasible)."""
        if vp == 0.0:
            return 0.0 if e.distance == self.target else -1.0
        return (self.target - e.distance) / vp

    def _slack(self, vp: float, T: float) -> float:
        """psi(vp) = T / (total time) - 1 on the feasible set (t_c >= 0), -1 elsewhere (and at vp = 0)."""
        e = self.evaluate(vp)
        tc = self._cruise_time(vp, e)
        if tc < 0.0:
            return -1.0
        return T / (e.time + tc) - 1.0 if e.time + tc > 0.0 else 1.0

    def _search_branch(self, T: float, v_far: float, t_far: float) -> tuple[_Plan | None, float]:
        """Find total time T on the branch between vp = 0 and v_far (total time t_far <= T there).

        Returns (plan, 0) for a true root, or (None, x) with x an infeasible point next to the jump that
        ends the branch before T is reached.
        """
        slack_far = max(T / t_far - 1.0, 0.0) if t_far > 0.0 else 1.0   # (a stationary axis has t_far = 0)
        # Relative accuracy only: the slack is steep (~1/vp) when T is long and the root close to 0.
        x, fx, y, fy = _brent(lambda vp: self._slack(vp, T), 0.0, v_far, -1.0, slack_far, 1e-300)
        for vp, slack in ((x, fx), (y, fy)):
            e = self.evaluate(vp)
            # With t_c = T - T(vp) the distance misses by vp (T - total time) ~ -vp T slack.
            if (slack != -1.0 and e.time <= T * (1.0 + _DURATION_RTOL)
                    and abs(vp * T * slack) <= 1e-12 * max(1.0, abs(self.target), abs(e.distance))):
                return self._plan(vp, e, max(T - e.time, 0.0)), 0.0
        return None, (x if fx == -1.0 else y)

    def _distance_root(self, a: float, b: float) -> tuple[float, float]:
        """A root r of D(vp) = target in [a, b] (sign change known) and T(r)."""
        target = self.target
        fa = self.evaluate(a).distance - target
        fb = self.evaluate(b).distance - target
        x, _, _, _ = _brent(lambda vp: self.evaluate(vp).distance - target, a, b, fa, fb,
                            1e-15 * max(abs(a), abs(b)))
        return x, self.evaluate(x).time

    def fixed_duration(self, T: float, fastest: _Plan) -> tuple[_Plan | None, float]:
        """Member of duration T >= fastest.duration, or (None, T_next > T): the next duration reached.

        Branches are searched from the minimum-time one towards vp = 0 (module docstring). When a branch
        ends (at a root of D = target) before reaching T, the next one ends at vp = 0 on the side `side0`
        where a small cruise velocity closes the distance. Its other end is a root of D = target between
        0 and the point where the previous branch ended (same side), or else side0 V or a root of
        D = target between side0 V and 0.
        """
        if T <= fastest.duration * (1.0 + _DURATION_RTOL) or fastest.vp == 0.0:
            return fastest._replace(tc=fastest.tc + max(T - fastest.duration, 0.0), duration=T), T
        v_far, t_far = fastest.vp, fastest.duration
        side0 = 0.0                                     # sign of the small cruise velocities that work
        searched = set()
        while v_far not in searched:                    # every branch ends nearer to vp = 0 than the last
            searched.add(v_far)
            plan, infeasible = self._search_branch(T, v_far, t_far)
            if plan is not None:
                return plan, T
            if side0 == 0.0:
                e0 = self.evaluate(0.0)
                if e0.distance == self.target:          # waiting at v = 0 closes the distance exactly
                    return self._plan(0.0, e0, T - e0.time), T
                side0 = math.copysign(1.0, self.target - e0.distance)
            if math.copysign(1.0, v_far) == side0:
                v_far, t_far = self._distance_root(0.0, infeasible)
            else:
                v_far = side0 * self.L.V
                e_far = self.evaluate(v_far)
                tc_far = self._cruise_time(v_far, e_far)
                if tc_far >= 0.0:
                    t_far = e_far.time + tc_far
                else:
                    v_far, t_far = self._distance_root(v_far, 0.0)
            if T < t_far * (1.0 - _DURATION_RTOL):
                return None, t_far
        raise TrajectoryInfeasible(f"no branch of the profile family reaches the duration {T!r}")


# ----------------------------------------------------------------------------------------------------
# Profiles
# ----------------------------------------------------------------------------------------------------

def _accel_change_segments(a: float, b: float, L: _Lim) -> list[tuple[float, ...]]:
    """Snap +-S, 0, -+S; the last segment carries the exact end acceleration b."""
    d = b - a
    tau, h = _jerk_pulse(abs(d), L)
    s = math.copysign(L.S, d)
    return [(tau, s), (h, 0.0), (tau, -s, b)]


def _plan_segments(plan: _Plan, a0: float, a1: float, L: _Lim) -> list[tuple[float, ...]]:
    """(duration, snap[, exact end acceleration]) of every segment of a plan."""
    return (_accel_change_segments(a0, plan.ap0, L) + [(plan.h0, 0.0)] + _accel_change_segments(plan.ap0, 0.0, L)
            + [(plan.tc, 0.0)]
            + _accel_change_segments(0.0, plan.ap1, L) + [(plan.h1, 0.0)] + _accel_change_segments(plan.ap1, a1, L))


class AxisProfile:
    """One axis: piecewise-constant snap, i.e. a quartic polynomial per segment.

    Attributes (arrays of shape (n,)): `t0` segment start times, `snap`, and the state at each segment
    start `p`, `v`, `a`, `j`; `duration` is the end time of the last segment. The states are propagated
    segment by segment, and a final zero-snap segment starting at `duration` holds the end state, so that
    evaluating at the end does not lose the digits of t - t0 (which matter for long, high-snap profiles).
    """

    __slots__ = ("t0", "snap", "p", "v", "a", "j", "duration")

    def __init__(self, p0: float, v0: float, a0: float, segments: Sequence[tuple[float, ...]],
                 duration: float | None = None):
        """Propagate (p0, v0, a0, jerk 0) through (duration, snap[, exact end acceleration]) segments.

        An exact end acceleration (of a completed jerk pulse) replaces the propagated one, whose
        round-off would otherwise integrate into a drift over a long cruise. `duration` overrides the
        summed durations (for synchronized axes: equal to them up to round-off).
        """
        segments = [seg for seg in segments if seg[0] > 0.0] + [(0.0, 0.0)]
        n = len(segments)
        t0, snap, p, v, a, j = (np.empty(n) for _ in range(6))
        t, pk, vk, ak, jk = 0.0, float(p0), float(v0), float(a0), 0.0
        for k, (dt, s, *a_end) in enumerate(segments):
            t0[k], snap[k], p[k], v[k], a[k], j[k] = t, s, pk, vk, ak, jk
            pk += dt * (vk + dt * (ak / 2.0 + dt * (jk / 6.0 + dt * s / 24.0)))
            vk += dt * (ak + dt * (jk / 2.0 + dt * s / 6.0))
            ak = a_end[0] if a_end else ak + dt * (jk + dt * s / 2.0)
            jk += dt * s
            t += dt
        if duration is not None:
            t0[-1] = t = float(duration)
        self.t0, self.snap, self.p, self.v, self.a, self.j, self.duration = t0, snap, p, v, a, j, t

    @property
    def n_segments(self) -> int:
        """Number of segments, the final (end-state) one included."""
        return self.t0.shape[0]

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(p, v, a, j) at times t (scalar or array), clipped to [0, duration]."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.t0, t, side="right") - 1, 0, self.n_segments - 1)
        dt = t - self.t0[k]
        s, j, a, v, p = self.snap[k], self.j[k], self.a[k], self.v[k], self.p[k]
        return (p + dt * (v + dt * (a / 2.0 + dt * (j / 6.0 + dt * s / 24.0))),
                v + dt * (a + dt * (j / 2.0 + dt * s / 6.0)),
                a + dt * (j + dt * s / 2.0),
                j + dt * s)

    def end_state(self) -> tuple[float, float, float, float]:
        p, v, a, j = self.evaluate(self.duration)
        return float(p), float(v), float(a), float(j)


def _profile(problem: _AxisProblem, plan: _Plan, duration: float | None = None) -> AxisProfile:
    """The profile of a plan; `duration` (its duration up to round-off) is imposed exactly if given."""
    return AxisProfile(problem.p0, problem.v0, problem.a0, _plan_segments(plan, problem.a0, problem.a1, problem.L),
                       duration)


def min_time_profile(p0: float, v0: float, a0: float, p1: float, v1: float, a1: float,
                     lim: AxisLimits) -> AxisProfile:
    """Near-minimum-time snap-limited profile (p0, v0, a0, 0) -> (p1, v1, a1, 0) for one axis."""
    problem = _AxisProblem(p0, v0, a0, p1, v1, a1, lim)
    if problem.stationary:
        return AxisProfile(problem.p0, problem.v0, problem.a0, [])
    return _profile(problem, problem.min_time())


def profile_with_duration(p0: float, v0: float, a0: float, p1: float, v1: float, a1: float,
                          lim: AxisLimits, T: float) -> AxisProfile | None:
    """Profile of duration exactly T, or None if T is shorter than the minimum or in a gap (module docstring)."""
    problem = _AxisProblem(p0, v0, a0, p1, v1, a1, lim)
    if problem.stationary and T == 0.0:
        return AxisProfile(problem.p0, problem.v0, problem.a0, [])
    fastest = problem.min_time()
    if T < fastest.duration * (1.0 - _DURATION_RTOL):
        return None
    plan, _ = problem.fixed_duration(float(T), fastest)
    return None if plan is None else _profile(problem, plan, T)


# ----------------------------------------------------------------------------------------------------
# Task trajectories
# ----------------------------------------------------------------------------------------------------

class TaskTrajectory:
    """m synchronized axis profiles of common duration, sampled in one vectorized pass.

    The segments of all axes are laid end to end on one time line (axis i shifted by i (duration + 1)), so
    sampling every axis at N times is one searchsorted over m N queries, one gather of the Horner
    coefficients of the segments and a Horner scheme; no Python loop over samples or axes. The shifted
    times only locate the segments: t - t0 is formed from the unshifted ones, which keeps its digits.
    """

    def __init__(self, axes: Sequence[AxisProfile], duration: float, start: TaskState, end: TaskState):
        self.axes = tuple(axes)
        self.duration = float(duration)
        self.start, self.end = start, end
        self.dim = len(self.axes)
        self._offsets = np.arange(self.dim) * (self.duration + 1.0)
        self._t0 = np.concatenate([ax.t0 for ax in self.axes])
        self._starts = np.concatenate([ax.t0 + off for ax, off in zip(self.axes, self._offsets)])
        p, v, a, j, s = (np.concatenate([getattr(ax, name) for ax in self.axes])
                         for name in ("p", "v", "a", "j", "snap"))
        # Rows: Horner coefficients of y (5), yd (4), ydd (3) and yddd (2) at every segment start.
        self._coef = np.stack([p, v, a / 2.0, j / 6.0, s / 24.0,
                               v, a, j / 2.0, s / 6.0,
                               a, j, s / 2.0,
                               j, s])

    def _horner(self, t: np.ndarray, with_jerk: bool, ascending: bool = False) -> list[np.ndarray]:
        """y, yd, ydd (and yddd) at times t in [0, duration], each of shape (len(t), m)."""
        q = (t[None, :] + self._offsets[:, None]).reshape(-1)
        rows = self._coef if with_jerk else self._coef[:12]
        if ascending:           # q is sorted: repeat every segment over its run of samples
            counts = np.diff(np.append(np.searchsorted(q, self._starts, side="left"), q.size))
            c = np.repeat(rows, counts, axis=1)
            dt = np.tile(t, self.dim) - np.repeat(self._t0, counts)
        else:
            k = np.searchsorted(self._starts, q, side="right") - 1
            c = np.take(rows, k, axis=1)
            dt = np.tile(t, self.dim) - self._t0[k]
        out = [c[0] + dt * (c[1] + dt * (c[2] + dt * (c[3] + dt * c[4]))),
               c[5] + dt * (c[6] + dt * (c[7] + dt * c[8])),
               c[9] + dt * (c[10] + dt * c[11])]
        if with_jerk:
            out.append(c[12] + dt * c[13])
        return [x.reshape(self.dim, -1).T for x in out]

    def sample(self, t):
        """(y, yd, ydd, yddd) at times t clipped to [0, duration]: shape (m,) for scalar t, else t.shape + (m,)."""
        t_arr = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        out = self._horner(t_arr.reshape(-1), True)
        return tuple(x.reshape(t_arr.shape + (self.dim,)) for x in out)

    def sample_state(self, t: np.ndarray):
        """(y, yd, ydd) at times t (1-d) clipped to [0, duration], each (len(t), m): `sample` without the jerk,
        which a local trajectory's reference does not use (the same values, 2 of the 14 Horner rows less)."""
        return tuple(self._horner(np.clip(np.asarray(t, dtype=float), 0.0, self.duration), False))

    def sample_uniform(self, dt: float):
        """(t, y, yd, ydd) at t = 0, dt, 2 dt, ... and at exactly `duration` as the last sample; arrays (N, m)."""
        if not dt > 0.0:
            raise ValueError("sample_uniform: dt must be > 0")
        n = max(int(math.ceil(self.duration / dt - 1e-9)), 0)
        t = np.arange(n + 1) * dt
        t[n] = self.duration
        return (t, *self._horner(t, False, ascending=True))


def nearest_equivalent_angle(p0, p1):
    """p1 + 2 pi k nearest to p0 (elementwise); p1 = p0 + 2 pi k up to round-off maps to p0 itself."""
    p1 = np.asarray(p1, dtype=float)
    d = p1 - p0
    delta = d - 2.0 * math.pi * np.round(d / (2.0 * math.pi))
    roundoff = 8.0 * _EPS * (np.abs(p0) + np.abs(p1) + 2.0 * math.pi)
    return p0 + np.where(np.abs(delta) <= roundoff, 0.0, delta)


def _wrapped_targets(x0: TaskState, x1: TaskState, wrap) -> np.ndarray:
    """Target positions, wrapped axes replaced by the equivalent angle nearest to the start."""
    y1 = x1.y.copy()
    if wrap is not None:
        mask = np.asarray(wrap, dtype=bool).reshape(-1)
        if mask.shape[0] != x0.dim:
            raise ValueError("wrap must have one entry per task axis")
        y1[mask] = nearest_equivalent_angle(x0.y[mask], y1[mask])
    return y1


def plan_task_trajectory(x0: TaskState, x1: TaskState, limits: Sequence[AxisLimits],
                         wrap: Sequence[bool] | None = None, quantum: float | None = None) -> TaskTrajectory:
    """Synchronized near-minimum-time trajectory x0 -> x1 (paper Sec. VI-A, step 1; [17]).

    Every axis is planned in minimum time; the common duration is the largest; every axis is re-planned
    to that duration, and if one cannot reach it (a gap, module docstring), the duration is raised to the
    next one that every axis reaches. Wrapped axes go the shorter way; sampled angles are not re-wrapped.
    With `quantum` the duration is also rounded up to a whole number of quanta (the controller period), so
    that a trajectory sampled every quantum ends exactly on its last sample.
    """
    m = x0.dim
    if x1.dim != m or len(limits) != m:
        raise ValueError("x0, x1 and limits must have the same number of axes")
    y1 = _wrapped_targets(x0, x1, wrap)
    problems = [_AxisProblem(x0.y[i], x0.yd[i], x0.ydd[i], y1[i], x1.yd[i], x1.ydd[i], limits[i]) for i in range(m)]
    start = TaskState(x0.y, [pb.v0 for pb in problems], [pb.a0 for pb in problems])
    end = TaskState(y1, [pb.v1 for pb in problems], [pb.a1 for pb in problems])
    if all(pb.stationary for pb in problems):
        return TaskTrajectory([AxisProfile(pb.p0, pb.v0, pb.a0, []) for pb in problems], 0.0, start, end)
    fastest = [pb.min_time() for pb in problems]
    T = max(plan.duration for plan in fastest)
    for _ in range(100):
        if quantum:
            T = math.ceil(T / quantum - 1e-9) * quantum
        results = [pb.fixed_duration(T, best) for pb, best in zip(problems, fastest)]
        if all(plan is not None for plan, _ in results):
            break
        T = max(t_next for _, t_next in results)
    else:
        raise TrajectoryInfeasible("no common duration found for the axes")
    axes = [_profile(pb, plan, T) for pb, (plan, _) in zip(problems, results)]
    return TaskTrajectory(axes, T, start, end)
