"""Floor-inspection halls of any size at a fixed density of columns: the family of scenes of the scaling benchmark.

    python -m aerial_cap_planner.core.scene.halls --columns 400 --seed 0 > /tmp/hall_400_0.yaml
    aerial-cap benchmark --halls 40 160 400 1000 --runs 5 --out out/scale

A hall of about N columns is a floor of about 2.5 N m^2 (twice as long as wide: 14 x 7 m for 40 columns, 45 x 22 m
for 400, 71 x 35 m for 1000), walled, whose floor is inspected. The columns (radius 0.10-0.20 m, 2.5 m high) stand
on a triangular lattice of one point per 2.5 m^2 (spacing 1.70 m), each moved by a random offset of up to 0.17 m
and redrawn until it stands at least `gap` (0.95 m) from every neighbour surface to surface, for a vehicle 0.72 m
across with its 0.05 m margin on either side. Random sequential placement cannot reach this density with such
gaps (it jams near half of it: the `forest` generator placed 19 of its 45), hence the lattice. The start is near
the west wall and the goal near the east wall, both on the hall's long axis, with 1.2 m kept free around them
(so a hall has about N columns: 35 for 40, 164 for 160, 385 for 400, 1002 for 1000 with seed 0).
The same (columns, seed) always gives the same hall (numpy's PCG64).
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

AREA_PER_COLUMN = 2.5      # m^2
GAP = 0.95                 # m, surface to surface between columns
HEIGHT = 2.5               # m, walls and columns
RADIUS = (0.10, 0.20)      # m
JITTER = 0.17              # m, largest offset of a column from its lattice point
FREE_RADIUS = 1.2          # m kept free around the start and the goal (plus the column's radius)
FLOOR_LIMITS = {"velocity": [0.6, 0.6], "acceleration": [1.0, 1.0], "jerk": [4.0, 4.0], "snap": [20.0, 20.0]}


def hall_size(columns: int) -> tuple[float, float]:
    """Length and width [m] of the hall of `columns` columns (2.5 m^2 each, twice as long as wide)."""
    if columns < 1:
        raise ValueError(f"a hall needs at least one column, got {columns}")
    length = math.sqrt(2.0 * AREA_PER_COLUMN * columns)
    return length, length / 2.0


def _r(x: float) -> float:
    return round(float(x), 3)


def _box(name: str, size, position) -> dict:
    return {"name": name, "type": "box", "size": [_r(s) for s in size], "position": [_r(p) for p in position]}


def hall_columns(columns: int, seed: int, gap: float = GAP) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Centres (n, 2) and radii (n,) of the columns, and the hall's half length and half width."""
    length, width = hall_size(columns)
    hx, hy = length / 2.0, width / 2.0
    start, goal = np.array([-hx + 1.0, 0.0]), np.array([hx - 1.0, 0.0])
    spacing = math.sqrt(2.0 * AREA_PER_COLUMN / math.sqrt(3.0))     # triangular lattice, one point per 2.5 m^2
    row = spacing * math.sqrt(3.0) / 2.0
    rng = np.random.default_rng(seed)
    centres: list[np.ndarray] = []
    radii: list[float] = []
    cell: dict[tuple[int, int], list[int]] = {}      # lattice neighbours, for the gap check
    # The lattice fills the whole floor (its outer points half a spacing from the walls): columns near a wall
    # leave no passage along it, the robot goes between the columns.
    rows = max(1, round(width / row))
    per_row = max(1, round(length / spacing))
    y0 = -(rows - 1) * row / 2.0
    for i in range(rows):
        x0 = -(per_row - 1) * spacing / 2.0 + (0.25 if i % 2 else -0.25) * spacing
        for k in range(per_row):
            point = np.array([x0 + k * spacing, y0 + i * row])
            r = float(rng.uniform(*RADIUS))
            if min(np.linalg.norm(point - start), np.linalg.norm(point - goal)) < FREE_RADIUS + r + JITTER:
                continue
            near = [j for di in (-1, 0, 1) for dk in (-1, 0, 1) for j in cell.get((i + di, k + dk), [])]
            for _ in range(100):
                angle, rho = rng.uniform(0.0, 2.0 * math.pi), JITTER * math.sqrt(rng.uniform())
                c = point + rho * np.array([math.cos(angle), math.sin(angle)])
                inside = -hx + r < c[0] < hx - r and -hy + r < c[1] < hy - r
                if inside and all(np.linalg.norm(c - centres[j]) >= r + radii[j] + gap for j in near):
                    break
            else:
                c = point      # the lattice point itself always keeps the gap (spacing - 2 max radius - 2 jitter)
            cell.setdefault((i, k), []).append(len(centres))
            centres.append(c)
            radii.append(r)
    return np.array(centres), np.array(radii), hx, hy


def hall_scenario(columns: int, seed: int, gap: float = GAP) -> dict:
    """The scenario (as a YAML mapping) of the hall of about `columns` columns drawn with `seed`."""
    centres, radii, hx, hy = hall_columns(columns, seed, gap)
    t = 0.2
    obstacles = [{"name": "floor", "type": "plane", "normal": [0, 0, 1], "offset": 0.0, "inspection": True},
                 _box("wall_north", [2 * hx + 2 * t, t, HEIGHT], [0, hy + t / 2, HEIGHT / 2]),
                 _box("wall_south", [2 * hx + 2 * t, t, HEIGHT], [0, -hy - t / 2, HEIGHT / 2]),
                 _box("wall_west", [t, 2 * hy, HEIGHT], [-hx - t / 2, 0, HEIGHT / 2]),
                 _box("wall_east", [t, 2 * hy, HEIGHT], [hx + t / 2, 0, HEIGHT / 2])]
    obstacles += [{"name": f"column_{k}", "type": "cylinder", "radius": _r(r), "length": HEIGHT,
                   "position": [_r(c[0]), _r(c[1]), HEIGHT / 2]} for k, (c, r) in enumerate(zip(centres, radii))]
    margin = 0.3
    return {"name": f"hall_{columns}_s{seed}",
            "description": (f"A {2 * hx:.1f} m x {2 * hy:.1f} m floor-inspection hall with {len(centres)} columns "
                            f"(one per {AREA_PER_COLUMN} m^2 of lattice, radius {RADIUS[0]}-{RADIUS[1]} m, at least "
                            f"{gap} m apart surface to surface); start at the west end, goal at the east end. "
                            f"Generated by python -m aerial_cap_planner.core.scene.halls --columns {columns} "
                            f"--seed {seed}."),
            "obstacles": obstacles,
            "task": {"pointing": False,
                     "region": {"min": [_r(-hx + margin), _r(-hy + margin)], "max": [_r(hx - margin), _r(hy - margin)]},
                     "workspace": {"min": [_r(-hx + margin - 0.1), _r(-hy + margin - 0.1), -0.05],
                                   "max": [_r(hx - margin + 0.1), _r(hy - margin + 0.1), 0.1]},
                     "limits": FLOOR_LIMITS},
            "initial_state": {"tip": [_r(-hx + 1.0), 0.0, 0.0], "base_yaw": 0.0},
            "goal": [_r(hx - 1.0), 0.0, 0.0]}


def load_hall(columns: int, seed: int, gap: float = GAP):
    """The hall as a parsed Scenario (nothing written to disk)."""
    from aerial_cap_planner.core.scene.scenario import parse_scenario
    return parse_scenario(hall_scenario(columns, seed, gap))


def main(argv=None) -> int:
    import yaml
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--columns", type=int, required=True, help="about this many columns (2.5 m^2 each)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--gap", type=float, default=GAP, help="smallest gap between columns [m]")
    args = parser.parse_args(argv)
    sys.stdout.write(f"# Generated: python -m aerial_cap_planner.core.scene.halls --columns {args.columns} "
                     f"--seed {args.seed}\n")
    sys.stdout.write(yaml.safe_dump(hall_scenario(args.columns, args.seed, args.gap), sort_keys=False,
                                    default_flow_style=None, width=200))
    return 0


if __name__ == "__main__":
    sys.exit(main())
