"""Sealed goals: a goal that no motion of the tip on its surface reaches from the start, refused before the search.

The paper's RRT (Sec. VI) has no way to tell an unreachable goal from a hard one: it spends its whole budget and
reports the closest approach. Here a conservative test over the inspected surface refuses, before the first
iteration, a goal that the obstacles (a fenced-off area of the floor) and the task region's edges wall off from the
start for the tip alone. The tip is the least constrained body: the vehicle, the arm and the flexible components
(vehicle height, yaw, pitch; Sec. IV) can only forbid more, and they never take the tip off the surface, so a goal
the tip cannot reach is unreachable for the robot. The verdict never depends on the vehicle.

Why a path of the search is a path of this test. Along a tree path the desired tip (the task reference's surface
coordinates, on the tip surface, from the root's to within `goal_tolerance` of the goal) is continuous, stays in the
task region (every sample is checked, `SearchSpace.inside`) and moves at most V dt_c between two validity checks
(V the speed the surface axes' velocity limits allow, dt_c the simulator's check period). At each check the real tip
is within the robot's `tracking_error` e of it, and the tip sphere (radius r, centred at the end-effector frame, up
to the shape's offset) keeps the safety margin m from every obstacle but the inspected surface. So every desired tip
point p of the path has

    dist(p, obstacles) >= rho = r - |offset| + m - e - V dt_c

(the term V dt_c is counted in full, twice what the argument needs, so that the desired tip's sub-millimetre moves
between its 1 ms samples, past the region's edge or faster than V, are covered as well). A point closer than rho to
an obstacle is *blocked*: no path passes through it.

The grid. Leaves of about LEAF_M (at most MAX_LEAVES in all) tile the task region exactly, in the surface's
metric (arc length on a cylinder). A leaf is blocked only when every point of it is blocked: with c its centre, h
its half-diagonal in the metric and sd_i the signed distance to obstacle i (negative inside), every point p of the
cell has |p(s) - p(c)| <= h (the surface's points are no farther apart than their coordinates in its metric: equal
on a plane, a chord on a cylinder, the inner offset of a corner's rounded profile) and sd_i is 1-Lipschitz, so

    min_i sd_i(c) + h < rho   =>   every point of the cell is within rho of an obstacle.

No cell with a free point is ever marked blocked, whatever the cell size: the discretisation cannot seal a passage,
it can only fail to see a seal (a wall whose blocked band, its thickness plus 2 rho, is narrower than about
(2 + sqrt 2) leaves may keep no unbroken row of blocked leaves).
Cells are classified coarse to fine (blocks of 2^K leaves, each split in four where it is neither provably blocked
nor provably free of every obstacle, sd_i(c) - h >= rho), every obstacle's signed distance exact for boxes,
cylinders, spheres, capsules and planes and an upper bound for meshes (coal's distance outside, 0 inside) and point
clouds (the distance to the nearest occupied voxel's point). A continuous path visits a chain of cells in which each
two consecutive ones share a side or a corner, none of them blocked: so when the goal's cells (those within the goal
tolerance) are not 8-connected to the start's over the unblocked cells, no path exists, and the goal is *sealed*.
A cylinder whose angle range is the whole turn connects its first and last angle columns.

The workspace box of the tip is not used: like the vehicle, it can only forbid more, so leaving it out can miss a
seal and never makes one.

The grid, its labels and which obstacle blocked each cell are built once per scene (cached like the lead's grids,
at the warm-up); a query looks up two labels. A robot whose tool tip is not a sphere gets no verdict.
"""
from __future__ import annotations

import math
import time
from collections import OrderedDict
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin
from scipy import ndimage

from aerial_cap_planner.core.planning.lead_cache import _digest, _obstacle_key
from aerial_cap_planner.core.scene.collision import _world_aabb
from aerial_cap_planner.core.scene.surfaces import CylinderSurface
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop

LEAF_M = 0.02                  # m: the leaves' side in the surface's metric (coarser only beyond MAX_LEAVES)
MAX_LEAVES = 4_000_000
TOP_M = 1.5                    # m: about the side of the coarsest blocks the classification starts from
MAX_SCENES = 8                 # scenes kept per process (least recently used dropped)

_CACHE: OrderedDict[str, "SealGrid"] = OrderedDict()


@dataclass(frozen=True)
class Sealed:
    """A sealed goal: the obstacles bounding the smaller of the two regions (the goal's or the start's), and whether
    the task region's edge bounds it too."""

    surface: str
    enclosed: str                   # "goal" or "start": whose region is the smaller one
    obstacles: tuple[str, ...]
    region_edge: bool
    clearance: float
    radius: float                   # rho: how close to an obstacle a desired tip point is blocked

    def reason(self) -> str:
        names = ", ".join(repr(n) for n in self.obstacles) or "no obstacle"
        edge = " with the task region's edge" if self.region_edge else ""
        verb = "encloses" if len(self.obstacles) == 1 and not self.region_edge else "enclose"
        return (f"the goal is sealed off on surface {self.surface!r}: no free path for the tip from the start (tip "
                f"sphere at clearance {self.clearance:.3f} m); {names}{edge} {verb} the {self.enclosed}")


@dataclass
class SealGrid:
    """The leaves of a task region: blocked ones, the obstacle that blocked each (-1: none), the 8-connected labels
    of the others (0: blocked) and the bounding slices of each label."""

    lower: np.ndarray               # (2,) surface coordinates of the grid's corner
    step: np.ndarray                # (2,) leaf size in surface coordinates
    metric: np.ndarray              # (2,) metres per surface unit
    blocked: np.ndarray             # (n0, n1) bool
    blocker: np.ndarray             # (n0, n1) int32
    labels: np.ndarray              # (n0, n1) int32
    slices: list
    names: tuple[str, ...]
    wrap: bool                      # the second axis closes on itself (a whole turn of a cylinder)
    radius: float
    build_s: float

    @property
    def half_diagonal(self) -> float:
        return 0.5 * float(np.hypot(*(self.step * self.metric)))

    def cell_of(self, s: np.ndarray) -> tuple[int, int]:
        k = np.floor((np.asarray(s, dtype=float) - self.lower) / self.step).astype(int)
        n = np.array(self.blocked.shape)
        if self.wrap:
            k[1] %= n[1]
        k = np.clip(k, 0, n - 1)
        return int(k[0]), int(k[1])


# ---------------------------------------------------------------------------------------------- the verdict
def tip_clearance_radius(loop: ClosedLoop, v_max: np.ndarray, metric: np.ndarray) -> float | None:
    """rho (module docstring) for this loop and the surface axes' velocity limits (surface units per s); None when
    the tool tip is not a sphere (no verdict)."""
    tips = [s for s in loop.plant_model.collision_shapes if s.tool_tip]
    if not tips or tips[0].kind != "sphere":
        return None
    spec = tips[0]
    radius = spec.dims[0] - float(np.linalg.norm(spec.placement.translation))
    sim = loop.simulator.config
    jump = float(np.hypot(*(np.asarray(v_max) * metric))) * sim.check_every * sim.dt
    return radius + loop.checker.margin - loop.plant_model.limits.tracking_error - jump


def sealed_goal(loop: ClosedLoop, lower: np.ndarray, upper: np.ndarray, v_max: np.ndarray, start_s: np.ndarray,
                goal_s: np.ndarray, goal_tolerance: float) -> Sealed | None:
    """A Sealed when no path of the tip on the surface joins the start (surface coordinates) to within
    `goal_tolerance` of the goal; None when one may exist (or no verdict can be given)."""
    grid = seal_grid(loop, lower, upper, v_max)
    if grid is None:
        return None
    start = grid.cell_of(start_s)
    label = int(grid.labels[start])
    if label == 0:          # a valid start cannot be in a blocked cell: no verdict rather than a wrong one
        return None
    goal_labels = _goal_labels(grid, loop, goal_s, goal_tolerance)
    if not goal_labels or label in goal_labels:
        return None
    goal_size = sum(_size(grid, k) for k in goal_labels)
    enclosed, labels = ("goal", goal_labels) if goal_size <= _size(grid, label) else ("start", {label})
    names, edge = _boundary(grid, labels)
    return Sealed(loop.scenario.inspection.name, enclosed, names, edge, loop.checker.margin, grid.radius)


def _goal_labels(grid: SealGrid, loop: ClosedLoop, goal_s: np.ndarray, tolerance: float) -> set[int]:
    """Labels of the unblocked cells a desired tip within `tolerance` of the goal may lie in: those whose centre is
    within tolerance + h of it (3-D), searched within twice that in surface coordinates (points that close on the
    shipped surfaces are at most pi/2 farther apart along them than in space)."""
    surface = loop.scenario.tip_surface
    goal = surface.point(np.asarray(goal_s, dtype=float))
    reach = tolerance + grid.half_diagonal
    span = np.ceil(2.0 * reach / (grid.step * grid.metric)).astype(int) + 1
    c = np.array(grid.cell_of(goal_s))
    n = np.array(grid.blocked.shape)
    i = np.arange(max(0, c[0] - span[0]), min(n[0], c[0] + span[0] + 1))
    j = np.arange(c[1] - span[1], c[1] + span[1] + 1)
    j = j % n[1] if grid.wrap else j[(j >= 0) & (j < n[1])]
    ii, jj = np.meshgrid(i, np.unique(j), indexing="ij")
    centres = grid.lower + (np.stack([ii, jj], axis=-1) + 0.5) * grid.step
    near = np.linalg.norm(surface.point(centres) - goal, axis=-1) <= reach
    labels = grid.labels[ii[near], jj[near]]
    return {int(k) for k in labels if k}


def _size(grid: SealGrid, label: int) -> int:
    window = grid.slices[label - 1]
    return int(np.count_nonzero(grid.labels[window] == label))


def _boundary(grid: SealGrid, labels: set[int]) -> tuple[tuple[str, ...], bool]:
    """The obstacles that blocked the cells next to the regions `labels`, and whether a region reaches the grid's
    edge (an edge that does not wrap)."""
    n0, n1 = grid.blocked.shape
    found: set[int] = set()
    edge = False
    for label in labels:
        rows, cols = grid.slices[label - 1]
        window = (slice(max(0, rows.start - 1), min(n0, rows.stop + 1)),
                  slice(max(0, cols.start - 1), min(n1, cols.stop + 1)))
        region = grid.labels[window] == label
        ring = ndimage.binary_dilation(region, structure=np.ones((3, 3), dtype=bool)) & grid.blocked[window]
        found.update(int(k) for k in np.unique(grid.blocker[window][ring]) if k >= 0)
        edge |= rows.start == 0 or rows.stop == n0
        edge |= not grid.wrap and (cols.start == 0 or cols.stop == n1)
        if grid.wrap and (cols.start == 0 or cols.stop == n1):      # the region's cells across the seam
            seam = grid.labels[:, [0, n1 - 1]] == label
            across = grid.blocked[:, [n1 - 1, 0]]
            ring = ndimage.binary_dilation(seam, structure=np.ones((3, 1), dtype=bool)) & across
            found.update(int(k) for k in np.unique(grid.blocker[:, [n1 - 1, 0]][ring]) if k >= 0)
    return tuple(grid.names[k] for k in sorted(found)), bool(edge)


# ---------------------------------------------------------------------------------------------- the grid
def seal_grid(loop: ClosedLoop, lower: np.ndarray, upper: np.ndarray, v_max: np.ndarray) -> SealGrid | None:
    """The process's SealGrid of this scene and task region (built on first use); None without a verdict."""
    surface = loop.scenario.tip_surface
    metric = np.array([1.0, surface.radius if isinstance(surface, CylinderSurface) else 1.0])
    radius = tip_clearance_radius(loop, v_max, metric)
    if radius is None:
        return None
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    wrap = bool(surface.wrap[1]) and upper[1] - lower[1] >= 2 * np.pi - 1e-9
    if wrap:
        upper = upper.copy()
        upper[1] = lower[1] + 2 * np.pi
    obstacles = [o for o in loop.checker.obstacles if not o.inspection]
    key = _digest(repr(surface), lower, upper, radius, wrap, LEAF_M, MAX_LEAVES,
                  tuple(_obstacle_key(o) for o in obstacles))
    grid = _CACHE.get(key)
    if grid is None:
        grid = build_seal_grid(surface, obstacles, lower, upper, metric, radius, wrap)
        _CACHE[key] = grid
        while len(_CACHE) > MAX_SCENES:
            _CACHE.popitem(last=False)
    _CACHE.move_to_end(key)
    return grid


def clear_cache() -> None:
    """Forget every scene's grid (tests)."""
    _CACHE.clear()


def build_seal_grid(surface, obstacles: list, lower: np.ndarray, upper: np.ndarray, metric: np.ndarray,
                    radius: float, wrap: bool) -> SealGrid:
    """Classify the leaves of [lower, upper] (module docstring) and label the unblocked ones."""
    began = time.perf_counter()
    span = (upper - lower) * metric
    n = np.maximum(1, np.ceil(span / LEAF_M).astype(int))
    if n[0] * n[1] > MAX_LEAVES:
        n = np.maximum(1, np.floor(n / math.sqrt(n[0] * n[1] / MAX_LEAVES)).astype(int))
    step = (upper - lower) / n
    blocked = np.zeros(tuple(n), dtype=bool)
    blocker = np.full(tuple(n), -1, dtype=np.int32)
    if obstacles:
        _classify(surface, _Distances(obstacles), lower, step, metric, radius, blocked, blocker)
    labels, _ = ndimage.label(~blocked, structure=np.ones((3, 3), dtype=bool))
    if wrap:
        labels = _join_seam(labels)
    slices = ndimage.find_objects(labels)
    return SealGrid(lower, step, metric, blocked, blocker, labels.astype(np.int32), slices,
                    tuple(o.name for o in obstacles), wrap, radius, time.perf_counter() - began)


def _classify(surface, distances: "_Distances", lower, step, metric, radius, blocked, blocker) -> None:
    """Coarse to fine: every block provably blocked (min sd + h < rho) is filled, one provably clear of every
    obstacle (sd - h >= rho for all) left free, the others split in four down to single leaves (left free)."""
    n = np.array(blocked.shape)
    leaf = step * metric
    levels = max(0, int(math.ceil(math.log2(max(1.0, TOP_M / float(np.min(leaf)))))))
    size = 2 ** levels
    top = -(-n // size)
    i, j = np.meshgrid(np.arange(top[0]) * size, np.arange(top[1]) * size, indexing="ij")
    origins = np.stack([i.ravel(), j.ravel()], axis=1)
    h = 0.5 * float(np.hypot(*(size * leaf)))
    centres = surface.point(lower + (origins + 0.5 * size) * step)
    cell, obstacle = distances.near(centres, max(radius + h, 0.0))
    while len(origins):
        h = 0.5 * float(np.hypot(*(size * leaf)))
        centres = surface.point(lower + (origins + 0.5 * size) * step)
        sd = distances.signed(centres[cell], obstacle)
        best = np.full(len(origins), np.inf)
        np.minimum.at(best, cell, sd)
        full = np.flatnonzero(best + h < radius)
        if len(full):
            first = np.full(len(origins), -1, dtype=np.int64)
            hit = np.flatnonzero(sd == best[cell])
            first[cell[hit[::-1]]] = obstacle[hit[::-1]]        # the first obstacle at the smallest distance
            _fill(blocked, blocker, origins[full], size, first[full])
        keep = (sd - h < radius) & ~(best[cell] + h < radius)
        if size == 1:
            break
        cell, obstacle = cell[keep], obstacle[keep]
        mixed, cell = np.unique(cell, return_inverse=True)
        half = size // 2
        children = (origins[mixed][:, None, :] + half * np.array([[0, 0], [0, 1], [1, 0], [1, 1]])).reshape(-1, 2)
        inside = np.all(children < n, axis=1)
        # each pair of a split block goes to its four children (the children outside the grid dropped)
        cell = (4 * cell[:, None] + np.arange(4)).ravel()
        obstacle = np.repeat(obstacle, 4)
        renumber = np.cumsum(inside) - 1
        valid = inside[cell]
        origins, cell, obstacle, size = children[inside], renumber[cell[valid]], obstacle[valid], half


def _fill(blocked, blocker, origins, size, who) -> None:
    if size == 1:
        blocked[origins[:, 0], origins[:, 1]] = True
        blocker[origins[:, 0], origins[:, 1]] = who
        return
    for (i, j), k in zip(origins, who):
        blocked[i:i + size, j:j + size] = True
        blocker[i:i + size, j:j + size] = k


def _join_seam(labels: np.ndarray) -> np.ndarray:
    """Labels with the regions that meet across the seam of a whole turn (last column next to the first) merged."""
    n0, n1 = labels.shape
    parent = np.arange(labels.max() + 1)

    def root(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for i in range(n0):
        a = labels[i, n1 - 1]
        if not a:
            continue
        for di in (-1, 0, 1):
            if 0 <= i + di < n0 and labels[i + di, 0]:
                ra, rb = root(a), root(labels[i + di, 0])
                if ra != rb:
                    parent[max(ra, rb)] = min(ra, rb)
    roots = np.array([root(k) for k in range(len(parent))])
    _, compact = np.unique(roots, return_inverse=True)        # 0 stays 0 (blocked): it is its own smallest root
    return compact.reshape(roots.shape)[labels]


# ---------------------------------------------------------------------------------------------- signed distances
class _Distances:
    """Signed distances (negative inside; an upper bound where not exact) from points to the obstacles."""

    def __init__(self, obstacles: list):
        self.obstacles = obstacles
        boxes = []
        for o in obstacles:
            box = _world_aabb(pin.GeometryObject(o.name, 0, 0, o.placement, o.geometry())) if o.bounded else None
            boxes.append(box if box is not None else (np.full(3, -np.inf), np.full(3, np.inf)))
        self.lower = np.array([b[0] for b in boxes])
        self.upper = np.array([b[1] for b in boxes])
        self.kinds = np.array([o.kind for o in obstacles])
        self.size = np.array([(tuple(o.size) + (0.0, 0.0, 0.0))[:3] for o in obstacles], dtype=float)
        self.normal = np.array([np.zeros(3) if o.normal is None else np.asarray(o.normal, dtype=float)
                                for o in obstacles])
        self.offset = np.array([o.offset for o in obstacles], dtype=float)
        self.rotation = np.array([o.placement.rotation for o in obstacles])
        self.translation = np.array([o.placement.translation for o in obstacles])
        self._trees: dict[int, object] = {}

    def near(self, points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """(point, obstacle) index pairs with the point within `radius` of the obstacle's box."""
        cells, owners = [], []
        for k in range(len(self.obstacles)):
            gap = np.maximum(np.maximum(self.lower[k] - points, points - self.upper[k]), 0.0)
            close = np.flatnonzero(np.einsum("nj,nj->n", gap, gap) <= radius * radius + 1e-12)
            cells.append(close)
            owners.append(np.full(len(close), k, dtype=np.int64))
        return np.concatenate(cells).astype(np.int64), np.concatenate(owners)

    def signed(self, points: np.ndarray, obstacle: np.ndarray) -> np.ndarray:
        """sd of each point to its obstacle (pairs)."""
        out = np.empty(len(points))
        for kind in np.unique(self.kinds[obstacle]) if len(obstacle) else ():
            rows = np.flatnonzero(self.kinds[obstacle] == kind)
            which = obstacle[rows]
            if kind in ("mesh", "octree"):
                for k in np.unique(which):
                    mine = rows[which == k]
                    out[mine] = self._bound(int(k), points[mine])
                continue
            if kind == "plane":
                normal = self.normal[which]
                out[rows] = (np.einsum("nj,nj->n", normal, points[rows]) - self.offset[which]) / np.linalg.norm(
                    normal, axis=1)
                continue
            local = np.einsum("nji,nj->ni", self.rotation[which], points[rows] - self.translation[which])
            out[rows] = _primitive(kind, local, self.size[which])
        return out

    def _bound(self, k: int, points: np.ndarray) -> np.ndarray:
        """Meshes: coal's distance from the point (0 when touching or inside); point clouds: the distance to the
        nearest voxel centre (inside its occupied voxel). Both >= the signed distance."""
        obstacle = self.obstacles[k]
        if obstacle.kind == "octree":
            if k not in self._trees:
                from scipy.spatial import cKDTree
                self._trees[k] = cKDTree(np.asarray(obstacle.voxels.centres, dtype=float))
            local = (points - self.translation[k]) @ self.rotation[k]
            return self._trees[k].query(local)[0]
        geometry, pose = obstacle.geometry(), coal.Transform3s(self.rotation[k], self.translation[k])
        point = coal.Sphere(1e-6)
        out = np.empty(len(points))
        for m, p in enumerate(points):
            request, result = coal.DistanceRequest(), coal.DistanceResult()
            distance = coal.distance(point, coal.Transform3s(np.eye(3), p), geometry, pose, request, result)
            out[m] = max(float(distance), 0.0) + 1e-6 + 1e-6      # the point's radius and coal's tolerance
        return out


def _primitive(kind: str, p: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Exact signed distance from local points (n, 3) to boxes (full extents), cylinders and capsules (radius,
    length along z) and spheres (radius)."""
    if kind == "box":
        q = np.abs(p) - 0.5 * size
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
    if kind == "cylinder":
        d = np.stack([np.hypot(p[:, 0], p[:, 1]) - size[:, 0], np.abs(p[:, 2]) - 0.5 * size[:, 1]], axis=1)
        return np.linalg.norm(np.maximum(d, 0.0), axis=1) + np.minimum(d.max(axis=1), 0.0)
    if kind == "sphere":
        return np.linalg.norm(p, axis=1) - size[:, 0]
    if kind == "capsule":
        z = np.clip(p[:, 2], -0.5 * size[:, 1], 0.5 * size[:, 1])
        return np.linalg.norm(p - np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=1), axis=1) - size[:, 0]
    raise ValueError(f"no signed distance for a {kind}")
