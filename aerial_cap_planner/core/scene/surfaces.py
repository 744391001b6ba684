"""Inspection (constraint) surfaces and their charts (paper Sec. III: C_y = {y | f_y^c(y) = 0}).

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


Surface = PlaneSurface | CylinderSurface
