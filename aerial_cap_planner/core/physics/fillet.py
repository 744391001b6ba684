"""The rounded part of an inside corner as solid matter in the MuJoCo world: the surface the tip is planned on.

An inside corner (core/scene/surfaces.py CornerSurface) is planned on the two walls joined by a rounded profile,
so that the tip's reference, its pointing and the follow yaw are twice continuously differentiable (paper Sec.
III takes the contact surface smooth). The scene's obstacles are the two planes only: over the rounding the
planned tip leaves them, by up to 136 mm in the middle of inside_corner's 1.2 m rounding (0.2 mm already 0.1 m
inside its ends), so no controller can keep a contact force there on a plant whose world is the sharp corner.
The world the plant integrates therefore holds the rounding too, as the fillet the planner assumes.

MuJoCo collides convex shapes, and the fillet seen from the solid side is not convex: it is built from boxes, one
per chord of the profile, each with its top face on the chord (vertices on the profile, so the union's free
face is the inscribed polygon, at most SAGITTA proud of the profile) and DEPTH deep into the corner's solid
side, extruded HALF_LENGTH either way along the edge. The chords are spaced for a constant sagitta
(s = chord^2 kappa / 8, kappa the profile's curvature |dn/ds2|), so they are short where the profile turns fast.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SAGITTA = 2e-6      # m: the polygon's largest rise over the profile (a 0.05 mm preload's 4 %)
DEPTH = 0.05        # m: how deep each box reaches into the solid side (the tip penetrates micrometres)
HALF_LENGTH = 10.0  # m: along the edge either way from the profile's plane (the scenes' workspaces are 3-5 m)
GRID = 4001         # samples of the rounding for the curvature's integral


@dataclass(frozen=True)
class FilletBox:
    """One box of the fillet: centre, rotation (columns: its axes) and half sizes, world frame."""
    centre: np.ndarray
    rotation: np.ndarray
    half_size: np.ndarray


def matches_planes(surface, planes) -> bool:
    """Both of the corner's planes are among `planes` (obstacles of kind plane): the fillet joins walls that exist
    (a live scene without them gets none)."""
    def present(normal, offset):
        return any(np.allclose(o.normal, normal, atol=1e-9) and abs(o.offset - offset) <= 1e-9 for o in planes)
    return present(surface.normal_a, surface.offset_a) and present(surface.normal_b, surface.offset_b)


def fillet_boxes(surface, sagitta: float = SAGITTA, depth: float = DEPTH,
                 half_length: float = HALF_LENGTH) -> list[FilletBox]:
    """The boxes filling the rounding of the corner `surface` (its standoff is ignored: the profile itself)."""
    surface = surface.offset_by(-surface.standoff)
    half = 0.5 * surface.length
    s2 = np.linspace(-half, half, GRID)
    s = np.stack([np.zeros_like(s2), s2], axis=-1)
    _, dn, _ = surface.normal_at(s, np.tile([0.0, 1.0], (GRID, 1)), np.zeros((GRID, 2)))
    kappa = np.linalg.norm(dn, axis=-1)
    # chord^2 kappa / 8 = sagitta: the chord count per unit of s2 is sqrt(kappa / (8 sagitta)); cumulated, it
    # places the profile's vertices at equal steps of that count
    rate = np.sqrt(kappa / (8.0 * sagitta))
    count = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(s2))])
    chords = max(1, int(np.ceil(count[-1])))
    vertices = np.interp(np.linspace(0.0, count[-1], chords + 1), count, s2)
    vertices[0], vertices[-1] = -half, half
    points = surface.point(np.stack([np.zeros_like(vertices), vertices], axis=-1))
    edge = surface.axis
    middle_normal = surface.normal_at(np.stack([np.zeros(chords), 0.5 * (vertices[1:] + vertices[:-1])], axis=-1))
    boxes = []
    for a, b, n in zip(points[:-1], points[1:], middle_normal):
        along = (b - a) / np.linalg.norm(b - a)
        up = np.cross(edge, along)
        up *= np.sign(up @ n)                          # towards the free side
        rotation = np.column_stack([along, up, np.cross(along, up)])
        centre = 0.5 * (a + b) - 0.5 * depth * up
        boxes.append(FilletBox(centre, rotation, np.array([0.5 * np.linalg.norm(b - a), 0.5 * depth, half_length])))
    return boxes
