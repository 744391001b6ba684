"""Inspection (constraint) surfaces and their charts (paper Sec. III: C_y = {y | f_y^c(y) = 0}), and the free flight
between two of them (`FreeSpace`: no constraint, the tip's world position as coordinates).

A surface is parameterized by two coordinates s = (s1, s2): a plane by two in-plane coordinates, a
cylinder by (axial position, angle). The planner samples and plans in s, so every task trajectory lies on
the surface by construction; `point` maps s and its derivatives to the tip position p(s), p_dot, p_ddot
by the chain rule and `normal` gives the outward unit normal n(s) with its derivatives.

The tip is a sphere whose centre is the end-effector frame, so contact means the centre lies on the
surface offset outwards by the tip radius: `offset(r)` returns that surface.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np


def _orthonormal_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing `axis` to a right-handed frame (b1, b2, axis), b1 as close to +z as possible."""
    axis = axis / np.linalg.norm(axis)
    up = np.array([0.0, 0.0, 1.0])
    if abs(axis @ up) > 0.9:
        up = np.array([1.0, 0.0, 0.0])
    b1 = up - (up @ axis) * axis
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(axis, b1)
    return b1, b2


def _fmt(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.3g}" for x in np.asarray(v, dtype=float) + 0.0) + "]"


@dataclass(frozen=True)
class PlaneSurface:
    """The plane {p | n . p = offset}; coordinates s = (e1 . p, e2 . p).

    `axes` gives (e1, e2) explicitly (unit, orthogonal to n and to each other). Without it, the default rule:
    e1 is world +z projected on the plane (world +x instead when |n_z| > 0.9, i.e. the plane is within about
    26 deg of horizontal) and e2 = n x e1, so (e1, e2, n) is right-handed. For the floor (n = +z) the
    coordinates are the world x and y; for a vertical wall s1 is the height and s2 runs horizontally.
    """
    normal: np.ndarray
    offset: float
    axes: tuple[np.ndarray, np.ndarray] | None = None

    kind = "plane"
    wrap = (False, False)

    @functools.cached_property
    def basis(self) -> tuple[np.ndarray, np.ndarray]:
        # Cached: p(s) is evaluated for every sample, every local trajectory and every cell of the lead.
        if self.axes is not None:
            return self.axes
        return _orthonormal_basis(self.normal)

    def describe_basis(self) -> str:
        e1, e2 = self.basis
        return f"s1 along {_fmt(e1)}, s2 along {_fmt(e2)} [m] (plane normal {_fmt(self.normal)})"

    def offset_by(self, distance: float) -> "PlaneSurface":
        return replace(self, offset=self.offset + distance)

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        return p @ self.normal - self.offset

    def coordinates(self, p: np.ndarray) -> np.ndarray:
        e1, e2 = self.basis
        return np.stack([p @ e1, p @ e2], axis=-1)

    @functools.cached_property
    def _chart(self) -> tuple[np.ndarray, np.ndarray]:
        """(E, o): p(s) = s E + o, E the (2, 3) stacked basis, o = offset n (the lead evaluates p for every cell)."""
        return np.stack(self.basis, axis=0), self.offset * self.normal

    def point(self, s, sd=None, sdd=None):
        """p(s) and, when given s_dot and s_ddot, p_dot and p_ddot. Arrays of shape (..., 2) -> (..., 3)."""
        E, origin = self._chart
        p = np.asarray(s, dtype=float) @ E + origin
        if sd is None:
            return p
        return p, np.asarray(sd) @ E, np.asarray(sdd) @ E

    def normal_at(self, s, sd=None, sdd=None):
        s = np.asarray(s, dtype=float)
        n = np.broadcast_to(self.normal, s.shape[:-1] + (3,)).copy()
        if sd is None:
            return n
        return n, np.zeros_like(n), np.zeros_like(n)


@dataclass(frozen=True)
class CylinderSurface:
    """Outer surface of the cylinder of radius r about the line c + t a.

    Coordinates s = (t, phi): axial position along a from c and the angle about a, measured from b1 (the
    direction of +z projected orthogonally to a, i.e. the top of a horizontal pipe) towards b2 = a x b1.
    """
    center: np.ndarray
    axis: np.ndarray
    radius: float

    kind = "cylinder"
    wrap = (False, True)

    @functools.cached_property
    def basis(self) -> tuple[np.ndarray, np.ndarray]:
        return _orthonormal_basis(self.axis)

    def describe_basis(self) -> str:
        b1, b2 = self.basis
        return (f"s1 = axial position along {_fmt(self.axis)} from {_fmt(self.center)} [m], s2 = angle [rad] "
                f"about it from {_fmt(b1)} towards {_fmt(b2)}")

    def offset_by(self, distance: float) -> "CylinderSurface":
        return replace(self, radius=self.radius + distance)

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        rel = p - self.center
        radial = rel - np.multiply.outer(rel @ self.axis, self.axis)
        return np.linalg.norm(radial, axis=-1) - self.radius

    def coordinates(self, p: np.ndarray) -> np.ndarray:
        b1, b2 = self.basis
        rel = p - self.center
        return np.stack([rel @ self.axis, np.arctan2(rel @ b2, rel @ b1)], axis=-1)

    def normal_at(self, s, sd=None, sdd=None):
        """n(phi) = cos(phi) b1 + sin(phi) b2 and its time derivatives."""
        b1, b2 = self.basis
        s = np.asarray(s, dtype=float)
        phi = s[..., 1:2]
        n = np.cos(phi) * b1 + np.sin(phi) * b2
        if sd is None:
            return n
        tangent = -np.sin(phi) * b1 + np.cos(phi) * b2
        phid = np.asarray(sd)[..., 1:2]
        phidd = np.asarray(sdd)[..., 1:2]
        return n, phid * tangent, phidd * tangent - phid ** 2 * n

    def point(self, s, sd=None, sdd=None):
        """p = c + t a + r n(phi); p_dot = t_dot a + r n_dot; p_ddot = t_ddot a + r n_ddot."""
        s = np.asarray(s, dtype=float)
        t = s[..., 0:1]
        if sd is None:
            return self.center + t * self.axis + self.radius * self.normal_at(s)
        n, nd, ndd = self.normal_at(s, sd, sdd)
        sd = np.asarray(sd)
        sdd = np.asarray(sdd)
        p = self.center + t * self.axis + self.radius * n
        return p, sd[..., 0:1] * self.axis + self.radius * nd, sdd[..., 0:1] * self.axis + self.radius * ndd


_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(24)


@dataclass(frozen=True)
class CornerSurface:
    """The inside corner of two planes {n_a . p = offset_a} and {n_b . p = offset_b} (normals towards the free
    side), rounded over an arc length `length`, offset outwards (towards the free side) by `standoff` (the
    tip-sphere radius for the surface the tip centre follows).

    Coordinates s = (s1, s2): s1 = e . p, the position along the edge e (the planes' intersection, oriented
    upwards when it is not horizontal); s2 the arc length along the corner's own profile (standoff 0), 0 in the
    middle of the rounded part, negative on wall a, positive on wall b.

    The rounded part: over s2 in [-L, L] (L = length / 2) the normal turns from n_a to n_b through the angle beta
    between them, its angle alpha(s2) = beta A(u), u = s2 / L, A(u) = 15/16 (u - 2 u^3 / 3 + u^5 / 5 + 8 / 15):
    the curvature alpha' = beta 15/16 (1 - u^2)^2 / L is zero at both ends with a zero slope, so the normal
    is twice continuously differentiable along s2 and the tip's reference (position, pointing, follow yaw)
    has no step in velocity or acceleration where the profile meets the walls. (A circular fillet steps the
    normal's rate there: the follow yaw's rate jumped by s2_dot / R and the closed loop saturated the rotors.)
    The tightest radius of curvature is 16 L / (15 beta) (0.27 m for a 0.8 m rounding of a right angle). The
    profile point is the integral of its unit tangent (24-point Gauss-Legendre, exact to rounding for this
    smooth integrand); the walls continue it straight.
    """
    normal_a: np.ndarray
    offset_a: float
    normal_b: np.ndarray
    offset_b: float
    length: float
    standoff: float = 0.0

    kind = "corner"
    wrap = (False, False)

    @functools.cached_property
    def _frame(self):
        """(e, t_a, beta, P_a, P_b, d_b): the edge direction, the in-section direction along wall a away from wall b,
        the angle between the normals, where the rounding leaves wall a and meets wall b (on the plane e . p = 0),
        and the direction along wall b away from wall a."""
        n_a, n_b = self.normal_a, self.normal_b
        cos_beta = float(np.clip(n_a @ n_b, -1.0, 1.0))
        t_a = n_b - cos_beta * n_a
        t_a = t_a / np.linalg.norm(t_a)
        e = np.cross(n_a, t_a)
        if e[2] < -1e-9 or (abs(e[2]) <= 1e-9 and (e[1] < 0 or (e[1] == 0 and e[0] < 0))):
            e = -e
        beta = float(np.arccos(cos_beta))
        edge = np.linalg.solve(np.stack([n_a, n_b, e]), np.array([self.offset_a, self.offset_b, 0.0]))
        half = 0.5 * self.length
        chord = self._integral(np.array([half]), t_a, beta)[0]     # from where it leaves wall a to wall b
        P_a = edge - (n_b @ chord) / np.sin(beta) * t_a
        d_b = np.sin(beta) * n_a - np.cos(beta) * t_a
        return e, t_a, beta, P_a, P_a + chord, d_b

    def _alpha(self, s2, beta):
        """alpha(s2) and its first two derivatives (the normal's angle from n_a), arrays like s2."""
        half = 0.5 * self.length
        u = np.clip(s2 / half, -1.0, 1.0)
        inside = np.abs(s2) < half
        k = 15.0 / 16.0 * beta
        alpha = k * (u - 2.0 * u ** 3 / 3.0 + u ** 5 / 5.0 + 8.0 / 15.0)
        d1 = np.where(inside, k * (1.0 - u * u) ** 2 / half, 0.0)
        d2 = np.where(inside, -4.0 * k * u * (1.0 - u * u) / half ** 2, 0.0)
        return alpha, d1, d2

    def _integral(self, s2, t_a, beta):
        """Integral of the profile's unit tangent from -L to s2 (clipped to the rounded part), (..., 3)."""
        half = 0.5 * self.length
        top = np.clip(np.asarray(s2, dtype=float), -half, half)[..., None]
        sigma = -half + (top + half) * 0.5 * (_GAUSS_NODES + 1.0)                 # (..., 24)
        alpha = self._alpha(sigma, beta)[0][..., None]
        tangent = np.sin(alpha) * self.normal_a - np.cos(alpha) * t_a            # (..., 24, 3)
        return np.einsum("...k,...kj->...j", 0.5 * (top + half) * _GAUSS_WEIGHTS, tangent)

    @property
    def axis(self) -> np.ndarray:
        """The edge direction: the surface is invariant along it (the lead moves rest states along it)."""
        return self._frame[0]

    def describe_basis(self) -> str:
        e, t_a, beta, *_ = self._frame
        return (f"s1 = position along the edge {_fmt(e)} [m], s2 = arc length [m] along the profile rounded over "
                f"{self.length:.3g} m ({np.degrees(beta):.0f} deg between the normals), 0 in the middle of the "
                f"rounding, negative on the wall of normal {_fmt(self.normal_a)}, positive on the wall of normal "
                f"{_fmt(self.normal_b)}")

    def offset_by(self, distance: float) -> "CornerSurface":
        return replace(self, standoff=self.standoff + distance)

    def _normal_terms(self, s2):
        """For profile coordinates s2 (...,): the unit normal n, dn/dalpha (..., 3) and alpha's first two derivatives
        (..., 1)."""
        _, t_a, beta, *_ = self._frame
        alpha, d1, d2 = (x[..., None] for x in self._alpha(np.asarray(s2, dtype=float), beta))
        n = np.cos(alpha) * self.normal_a + np.sin(alpha) * t_a
        t = -np.sin(alpha) * self.normal_a + np.cos(alpha) * t_a      # dn/dalpha
        return n, t, d1, d2

    def _profile(self, s2):
        """For profile coordinates s2 (...,): the unit normal n, dn/ds2, d2n/ds2^2 and the profile point of the
        corner itself (standoff 0) with dp/ds2 and d2p/ds2^2, all (..., 3)."""
        e, t_a, beta, P_a, P_b, d_b = self._frame
        half = 0.5 * self.length
        s2 = np.asarray(s2, dtype=float)
        n, t, d1, d2 = self._normal_terms(s2)
        dn = t * d1
        ddn = -n * d1 ** 2 + t * d2
        col = s2[..., None]
        p = np.where(col <= -half, P_a - (col + half) * t_a, P_b + (col - half) * d_b)
        # the integral of the tangent (the costly part) only where the point lies on the rounding
        rounded = (s2 > -half) & (s2 < half)
        if np.any(rounded):
            p[rounded] = P_a + self._integral(s2[rounded], t_a, beta)
        dp = -t                                                        # the unit tangent (walls included)
        ddp = n * d1
        return n, dn, ddn, p, dp, ddp

    def normal_at(self, s, sd=None, sdd=None):
        s = np.asarray(s, dtype=float)
        n, t, d1, d2 = self._normal_terms(s[..., 1])
        dn, ddn = t * d1, -n * d1 ** 2 + t * d2
        if sd is None:
            return n
        v = np.asarray(sd)[..., 1:2]
        a = np.asarray(sdd)[..., 1:2]
        return n, dn * v, ddn * v ** 2 + dn * a

    def point(self, s, sd=None, sdd=None):
        """p = s1 e + p0(s2) + standoff n(s2), with its time derivatives by the chain rule."""
        e = self._frame[0]
        s = np.asarray(s, dtype=float)
        n, dn, ddn, p0, dp0, ddp0 = self._profile(s[..., 1])
        d = self.standoff
        p = s[..., 0:1] * e + p0 + d * n
        if sd is None:
            return p
        sd, sdd = np.asarray(sd), np.asarray(sdd)
        v1, v2, a1, a2 = sd[..., 0:1], sd[..., 1:2], sdd[..., 0:1], sdd[..., 1:2]
        dp = dp0 + d * dn
        ddp = ddp0 + d * ddn
        return p, v1 * e + v2 * dp, a1 * e + a2 * dp + v2 ** 2 * ddp

    def _nearest(self, p: np.ndarray):
        """(signed distance, s2) of each point (..., 3): its foot on the part of the profile nearest to it among
        those the foot lies on (wall a, the rounding by Newton's method on (p - p0(s2)) . tangent = 0, wall b); a
        point whose foot lies on none takes the nearer wall's."""
        e, t_a, beta, P_a, P_b, d_b = self._frame
        half, d = 0.5 * self.length, self.standoff
        p = np.asarray(p, dtype=float)
        rel = p - np.multiply.outer(p @ e, e)
        along_a = (rel - P_a) @ t_a
        dist_a, s2_a = (rel - P_a) @ self.normal_a - d, -half - along_a
        along_b = (rel - P_b) @ d_b
        dist_b, s2_b = (rel - P_b) @ self.normal_b - d, half + along_b
        # the rounding: the nearest of 33 profile samples, then Newton
        grid = np.linspace(-half, half, 33)
        samples = self._profile(grid)[3]                                            # (33, 3)
        gap = np.linalg.norm(rel[..., None, :] - samples, axis=-1)
        sigma = grid[np.argmin(gap, axis=-1)]
        for _ in range(8):
            n, _, _, p0, tangent, curvature = self._profile(sigma)
            r = rel - p0
            f = np.einsum("...j,...j->...", r, tangent)
            df = -1.0 + np.einsum("...j,...j->...", r, curvature)
            sigma = np.clip(sigma - f / np.where(np.abs(df) > 1e-9, df, -1.0), -half, half)
        n, _, _, p0, tangent, _ = self._profile(sigma)
        r = rel - p0
        on_f = np.abs(np.einsum("...j,...j->...", r, tangent)) < 1e-7
        dist_f = np.einsum("...j,...j->...", r, n) - d
        dist = np.stack([np.where(along_a >= 0, dist_a, np.nan), np.where(on_f, dist_f, np.nan),
                         np.where(along_b >= 0, dist_b, np.nan)], axis=-1)
        s2 = np.stack([s2_a, sigma, s2_b], axis=-1)
        key = np.where(np.isnan(dist), np.inf, np.abs(dist))
        none = np.all(np.isinf(key), axis=-1)[..., None]
        walls = np.stack([dist_a, np.full_like(dist_a, np.nan), dist_b], axis=-1)
        dist = np.where(none, walls, dist)
        key = np.where(none, np.where(np.isnan(walls), np.inf, np.abs(walls)), key)
        k = np.argmin(key, axis=-1)[..., None]
        return np.take_along_axis(dist, k, -1)[..., 0], np.take_along_axis(s2, k, -1)[..., 0]

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        """Distance to the surface, positive on the free side (exact near the surface)."""
        return self._nearest(p)[0]

    def coordinates(self, p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return np.stack([p @ self.axis, self._nearest(p)[1]], axis=-1)


def _smoothstep(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """sigma(u) = 10 u^3 - 15 u^4 + 6 u^5 on [0, 1] (0 before, 1 after) and its first two derivatives, which vanish
    at both ends: sigma is twice continuously differentiable across the clipping."""
    u = np.clip(u, 0.0, 1.0)
    return (u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u), 30.0 * u * u * (1.0 - u) ** 2,
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u))


@dataclass(frozen=True)
class FreeSpace:
    """The tip's free flight between two contacts: a task space without a constraint surface. Its coordinates are
    the tip centre's world position s = p (3 of them), `point` and `coordinates` the identity, and no point is
    off it (`signed_distance` 0, `offset_by` itself), so the planner's task-space map (Sec. III-IV) gives the tip
    position p(s) = s unchanged.

    `normal_at` is minus the pointing direction the task holds, turned from `d0` (the departing surface's -n, at
    the retract point `start`) to `d1` (the arriving surface's -n, at the approach point `end`) as a function of
    the progress along the chord: lambda(p) = (p - start) . e / L (e the chord's unit direction, L its length),
    the angle beta sigma(lambda) about d0 x d1 with the smoothstep sigma (module `_smoothstep`): d0 held behind
    the start, d1 beyond the end, the turn twice continuously differentiable in p, its time derivatives by the
    chain rule (lambda_dot = p_dot . e / L). Its rate is at most beta 1.875 |p_dot . e| / L (max sigma' = 1.875).
    """
    start: np.ndarray
    end: np.ndarray
    d0: np.ndarray
    d1: np.ndarray

    kind = "free"
    wrap = (False, False, False)

    @functools.cached_property
    def _turn(self) -> tuple[np.ndarray, float, float, np.ndarray, np.ndarray]:
        """(e, L, beta, e1, e2): the chord's direction and length, the angle from d0 to d1 and the orthonormal pair
        of their plane, d(phi) = cos(phi) e1 + sin(phi) e2 (any plane through d0 for opposite directions)."""
        chord = np.asarray(self.end, dtype=float) - np.asarray(self.start, dtype=float)
        length = float(np.linalg.norm(chord))
        if length < 1e-9:
            raise ValueError("FreeSpace: the flight's start and end coincide")
        d0, d1 = (np.asarray(d, dtype=float) / np.linalg.norm(d) for d in (self.d0, self.d1))
        axis = np.cross(d0, d1)
        if np.linalg.norm(axis) < 1e-9:
            axis = np.cross(d0, [1.0, 0.0, 0.0] if abs(d0[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        beta = float(np.arctan2(np.linalg.norm(np.cross(d0, d1)), d0 @ d1))
        return chord / length, length, beta, d0, np.cross(axis, d0)

    @property
    def turn_angle(self) -> float:
        """beta: the angle the pointing turns through over the flight [rad]."""
        return self._turn[2]

    @property
    def length(self) -> float:
        """L: the chord from the start to the end [m]."""
        return self._turn[1]

    def describe_basis(self) -> str:
        return (f"s = the tip's world position [m] (free flight from {_fmt(self.start)} to {_fmt(self.end)}, the "
                f"pointing turned from {_fmt(self.d0)} to {_fmt(self.d1)} with the progress along the chord)")

    def offset_by(self, distance: float) -> "FreeSpace":
        return self

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(p)[:-1])

    def coordinates(self, p: np.ndarray) -> np.ndarray:
        return np.array(p, dtype=float)

    def point(self, s, sd=None, sdd=None):
        s = np.array(s, dtype=float)
        if sd is None:
            return s
        return s, np.array(sd, dtype=float), np.array(sdd, dtype=float)

    def progress(self, p: np.ndarray) -> np.ndarray:
        """lambda(p), unclipped: 0 at the start, 1 at the end."""
        e, length, *_ = self._turn
        return (np.asarray(p, dtype=float) - self.start) @ e / length

    def normal_at(self, s, sd=None, sdd=None):
        """-d(p) (class docstring) and, with s_dot and s_ddot, its first two time derivatives."""
        e, length, beta, e1, e2 = self._turn
        sigma, ds, dds = _smoothstep(self.progress(s))
        phi = (beta * sigma)[..., None]
        d = np.cos(phi) * e1 + np.sin(phi) * e2
        if sd is None:
            return -d
        lam_d = np.asarray(sd, dtype=float) @ e / length
        lam_dd = np.asarray(sdd, dtype=float) @ e / length
        phid = (beta * ds * lam_d)[..., None]
        phidd = (beta * (dds * lam_d ** 2 + ds * lam_dd))[..., None]
        perp = -np.sin(phi) * e1 + np.cos(phi) * e2
        return -d, -phid * perp, -(phidd * perp - phid ** 2 * d)


Surface = PlaneSurface | CylinderSurface | CornerSurface | FreeSpace


def follow_yaw(surface, s, sd=None, sdd=None, branch: float = 0.0):
    """The vehicle yaw that puts the arm's plane through the surface normal n(s), the arm towards the surface:
    psi = atan2(-n_y, -n_x) (the body x axis along the horizontal part of -n), taken within pi of `branch` so
    that it is continuous wherever the horizontal part of n does not vanish and the yaw stays within pi of it.

    With s_dot, s_ddot: psi_dot = (n_x n_dot_y - n_y n_dot_x) / h and psi_ddot = (N_dot h - N h_dot) / h^2, with
    h = n_x^2 + n_y^2, N its numerator and N_dot = n_x n_ddot_y - n_y n_ddot_x, by the chain rule through n(s)
    (as the tip position and the pointing reference). Arrays (..., 2) -> (...,)."""
    if sd is None:
        n = surface.normal_at(s)
    else:
        n, nd, ndd = surface.normal_at(s, sd, sdd)
    raw = np.arctan2(-n[..., 1], -n[..., 0])
    psi = branch + (raw - branch + np.pi) % (2.0 * np.pi) - np.pi
    if sd is None:
        return psi
    h = n[..., 0] ** 2 + n[..., 1] ** 2
    N = n[..., 0] * nd[..., 1] - n[..., 1] * nd[..., 0]
    N_dot = n[..., 0] * ndd[..., 1] - n[..., 1] * ndd[..., 0]
    h_dot = 2.0 * (n[..., 0] * nd[..., 0] + n[..., 1] * nd[..., 1])
    return psi, N / h, (N_dot * h - N * h_dot) / h ** 2


def horizontal_normal(surface, s) -> np.ndarray:
    """|n_h|, the length of the horizontal part of the normal at s: where it vanishes the follow yaw is undefined."""
    n = surface.normal_at(s)
    return np.hypot(n[..., 0], n[..., 1])
