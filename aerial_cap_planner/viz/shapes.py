"""Triangle surfaces of the primitive shapes, for drawing (the collision model uses the exact shapes).

Every function returns (vertices (n, 3), triangles (m, 3)) in the shape's own frame, with the conventions of the
scenario and robot files: boxes centred with sides `size`, cylinders and capsules along the local z axis (a
capsule's `length` is that of its axis segment), discs in the local x-y plane.
"""
from __future__ import annotations

import numpy as np

Surface = tuple[np.ndarray, np.ndarray]


def box(size) -> Surface:
    half = np.asarray(size, dtype=float) / 2.0
    vertices = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float) * half
    # Two triangles per face; vertex index = 4 sx + 2 sy + sz with s in {0, 1}.
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    triangles = [t for a, b, c, d in faces for t in ((a, b, c), (a, c, d))]
    return vertices, np.array(triangles, dtype=np.int64)


def box_edges(size) -> np.ndarray:
    """The 12 edges of a box as (12, 2, 3) segments."""
    vertices, _ = box(size)
    pairs = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    return np.array([vertices[[a, b]] for a, b in pairs])


def cylinder(radius: float, length: float, segments: int = 32) -> Surface:
    """Side and both caps (a centre vertex per cap)."""
    angles = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
    bottom = np.column_stack([ring, np.full(segments, -length / 2)])
    top = np.column_stack([ring, np.full(segments, length / 2)])
    vertices = np.vstack([bottom, top, [[0.0, 0.0, -length / 2], [0.0, 0.0, length / 2]]])
    c_bottom, c_top = 2 * segments, 2 * segments + 1
    triangles = []
    for j in range(segments):
        k = (j + 1) % segments
        triangles += [(j, k, segments + k), (j, segments + k, segments + j),
                      (c_bottom, k, j), (c_top, segments + j, segments + k)]
    return vertices, np.array(triangles, dtype=np.int64)


def cylinder_outline(radius: float, length: float, segments: int = 32, generatrices: int = 8) -> list[np.ndarray]:
    """Polylines: both rims and a few lines along the axis (the shape readable where the shading is flat)."""
    angles = np.linspace(0.0, 2 * np.pi, segments + 1)
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
    lines = [np.column_stack([ring, np.full(segments + 1, z)]) for z in (-length / 2, length / 2)]
    for a in np.linspace(0.0, 2 * np.pi, generatrices, endpoint=False):
        x, y = radius * np.cos(a), radius * np.sin(a)
        lines.append(np.array([[x, y, -length / 2], [x, y, length / 2]]))
    return lines


def capsule(radius: float, length: float, segments: int = 16) -> Surface:
    """A capsule along z (a sphere when `length` is 0) as a latitude-longitude grid closed by two pole vertices."""
    rings = max(2, segments // 4)                      # latitude rows per hemisphere, the pole excluded
    step = np.pi / 2 / rings
    # Rows from the top pole down: the top cap's latitudes to its equator, then the bottom cap's from its equator.
    upper = np.pi / 2 - step * np.arange(1, rings + 1)
    rows = [(radius * np.cos(lat), radius * np.sin(lat) + length / 2) for lat in upper]
    rows += [(radius * np.cos(lat), -radius * np.sin(lat) - length / 2) for lat in step * np.arange(rings)]
    angles = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    grid = np.array([[r * np.cos(a), r * np.sin(a), z] for r, z in rows for a in angles])
    top, bottom = len(grid), len(grid) + 1
    vertices = np.vstack([grid, [[0.0, 0.0, radius + length / 2], [0.0, 0.0, -radius - length / 2]]])
    triangles = []
    for j in range(segments):
        k = (j + 1) % segments
        triangles.append((top, j, k))
        last = (len(rows) - 1) * segments
        triangles.append((bottom, last + k, last + j))
        for i in range(len(rows) - 1):
            a, b = i * segments + j, i * segments + k
            triangles += [(a, a + segments, b), (b, a + segments, b + segments)]
    return vertices, np.array(triangles, dtype=np.int64)


def sphere(radius: float, segments: int = 16) -> Surface:
    return capsule(radius, 0.0, segments)


def disc(radius: float, segments: int = 16) -> Surface:
    """A flat disc in the local x-y plane (a rotor's swept area)."""
    angles = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    rim = np.stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros(segments)], axis=1)
    vertices = np.vstack([[[0.0, 0.0, 0.0]], rim])
    triangles = [(0, 1 + j, 1 + (j + 1) % segments) for j in range(segments)]
    return vertices, np.array(triangles, dtype=np.int64)


def transformed(surface: Surface, rotation: np.ndarray, translation: np.ndarray) -> Surface:
    """The surface moved by the pose (rotation, translation): world = R local + t."""
    vertices, triangles = surface
    return np.asarray(vertices) @ np.asarray(rotation).T + np.asarray(translation), triangles


def merge(surfaces) -> Surface:
    """One vertex and triangle list of several surfaces (one plotly trace draws them all)."""
    vertices, triangles, offset = [], [], 0
    for v, t in surfaces:
        vertices.append(np.asarray(v, dtype=float))
        triangles.append(np.asarray(t, dtype=np.int64) + offset)
        offset += len(v)
    if not vertices:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.vstack(vertices), np.vstack(triangles)


def plane_in_box(normal, offset: float, lower, upper) -> Surface | None:
    """The polygon where the plane {p | n . p = offset} cuts the box [lower, upper], fan-triangulated; None when the
    plane misses the box."""
    n = np.asarray(normal, dtype=float)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    corners = np.array([[(lower, upper)[sx][0], (lower, upper)[sy][1], (lower, upper)[sz][2]]
                        for sx in (0, 1) for sy in (0, 1) for sz in (0, 1)])
    side = corners @ n - offset
    points = []
    for a in range(8):
        for b in range(a + 1, 8):
            if bin(a ^ b).count("1") != 1:
                continue
            if side[a] == 0.0:
                points.append(corners[a])
            if side[a] * side[b] < 0.0:
                w = side[a] / (side[a] - side[b])
                points.append(corners[a] + w * (corners[b] - corners[a]))
    if len(points) < 3:
        return None
    points = np.unique(np.round(np.array(points), 12), axis=0)
    if len(points) < 3:
        return None
    centre = points.mean(axis=0)
    # Order the cut's corners by angle about the normal.
    e1 = points[0] - centre
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n / np.linalg.norm(n), e1)
    rel = points - centre
    order = np.argsort(np.arctan2(rel @ e2, rel @ e1))
    vertices = np.vstack([[centre], points[order]])
    m = len(order)
    triangles = [(0, 1 + j, 1 + (j + 1) % m) for j in range(m)]
    return vertices, np.array(triangles, dtype=np.int64)
