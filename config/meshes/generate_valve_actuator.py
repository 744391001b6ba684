"""Writes valve_actuator.stl: a small valve actuator for `pipe_mesh_valve.yaml` (binary STL, 464 triangles, 23 KB).

    python config/meshes/generate_valve_actuator.py        # rewrites config/meshes/valve_actuator.stl

Frame: z up, origin at the bottom centre (where it sits on the pipe's top), metres. From the bottom: an
octagonal body (circumradius 0.12 m, 0.20 m high), a stem (radius 0.025 m, up to 0.26 m) and a handwheel
(a torus of major radius 0.10 m and tube radius 0.015 m, centred 0.27 m up). Every part is a closed surface.
Deterministic (no randomness): the file only changes when this script does.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def prism(radius: float, z0: float, z1: float, sides: int) -> list[np.ndarray]:
    """A closed regular prism about z: sides as two triangles each, both caps as fans."""
    ring = [np.array([radius * math.cos(2 * math.pi * k / sides), radius * math.sin(2 * math.pi * k / sides), 0.0])
            for k in range(sides)]
    lo = [p + [0, 0, z0] for p in ring]
    hi = [p + [0, 0, z1] for p in ring]
    bottom, top = np.array([0.0, 0.0, z0]), np.array([0.0, 0.0, z1])
    triangles = []
    for k in range(sides):
        n = (k + 1) % sides
        triangles += [np.array([lo[k], lo[n], hi[n]]), np.array([lo[k], hi[n], hi[k]])]
        triangles += [np.array([bottom, lo[n], lo[k]]), np.array([top, hi[k], hi[n]])]
    return triangles


def torus(major: float, minor: float, z: float, around: int, tube: int) -> list[np.ndarray]:
    def point(i: int, j: int) -> np.ndarray:
        u, v = 2 * math.pi * i / around, 2 * math.pi * j / tube
        r = major + minor * math.cos(v)
        return np.array([r * math.cos(u), r * math.sin(u), z + minor * math.sin(v)])

    triangles = []
    for i in range(around):
        for j in range(tube):
            a, b, c, d = point(i, j), point(i + 1, j), point(i + 1, j + 1), point(i, j + 1)
            triangles += [np.array([a, b, c]), np.array([a, c, d])]
    return triangles


def valve_actuator() -> list[np.ndarray]:
    return prism(0.12, 0.0, 0.20, 8) + prism(0.025, 0.20, 0.26, 12) + torus(0.10, 0.015, 0.27, 24, 8)


def write_binary_stl(path: Path, name: str, triangles: list[np.ndarray]) -> None:
    """Binary STL: 80-byte header, triangle count, then per triangle the normal, three vertices (float32)
    and a zero attribute word."""
    records = np.zeros(len(triangles), dtype=[("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])
    for k, tri in enumerate(triangles):
        normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        records[k]["normal"] = normal / (np.linalg.norm(normal) or 1.0)
        records[k]["vertices"] = tri
    header = name.encode().ljust(80, b" ")
    path.write_bytes(header + np.uint32(len(triangles)).tobytes() + records.tobytes())


if __name__ == "__main__":
    triangles = valve_actuator()
    out = Path(__file__).with_name("valve_actuator.stl")
    write_binary_stl(out, "valve_actuator", triangles)
    print(f"{out}: {len(triangles)} triangles")
