"""A geometric lead for the control-aware search: where in the task region the robot fits, and a path through it.

The paper's RRT samples the task region uniformly (Sec. VI), which makes narrow passages (a door, a slot, the
gaps of a maze) expensive: the tree fills the first room before a sample falls in the door. Like OMPL's Syclop
(Plaku, Kavraki and Vardi 2010), which layers a discrete lead over a low-level tree, the search here first
computes a cheap geometric lead and then biases part of its samples along it. Vertices are still only ever
created by the closed-loop steering and validated on the simulated motion: the lead changes which samples are
drawn, never what is accepted.

The lead is a shortest path (A*, 8-connected) over a grid of the inspection surface's two coordinates. A cell is
free when the robot at rest with its tip at the cell's centre is valid (collision-free, joint limits,
manipulability): the rest configuration of the start, moved rigidly with the surface's symmetry (a plane: the
translation between the two tip points; a cylinder: the axial translation, with one rest configuration solved
per grid column of angle), so that most cells cost one collision check instead of an inverse-kinematics solve.

Footprints, tried in this order until one gives a path:
1. "robot": the robot at its nominal posture.
2. "posture" (the scenario has flexible components and `posture` is on): the robot at its nominal posture or
   with the first L flexible components (vehicle height, then yaw; Sec. IV) held at one of a few values across
   their ranges, L = 1, 2, ... A cell is free when one posture fits. Each lead point keeps the range of the
   postures that fit there, so that the search samples those components within it along the lead (a vehicle
   that must pass under a beam is sampled low there), and the search starts with those components in its space
   instead of waiting for a stall to add them.
3. "tip": the tip sphere alone, where no posture tried passes and a posture change found by the closed-loop
   search may.
"""
from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.model.robot import RobotModel
from aerial_cap_planner.core.planning.search_space import euler_zyx
from aerial_cap_planner.core.scene.collision import tip_obstruction
from aerial_cap_planner.core.scene.surfaces import CylinderSurface, PlaneSurface
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop, StartStateError


@dataclass(frozen=True)
class GuideConfig:
    """How the lead is computed and used."""

    cell_size: float = 0.2         # m along the surface (a cylinder's angle cells: cell_size / radius)
    bias: float = 0.5              # fraction of the non-goal samples drawn along the lead
    lookahead: float = 1.2         # m: samples fall this far ahead of the tree's progress along the lead, at most
    spread: float = 0.25           # m: standard deviation of a sample around its lead point, at most
    reach: float = 0.4             # m: a lead point is reached once a vertex's tip is this close to it, at most
    narrow: str = "on"             # on: spread and reach shrink with the free width around each lead point
    max_cells: int = 40000         # a finer grid than this is coarsened
    min_cells_per_axis: int = 32
    wall_penalty: float = 3.0      # cost factor of moves out of a cell next to a blocked one
    budget_fraction: float = 0.2   # of the search's time limit, at most, for the lead
    posture: str = "on"            # on: the "posture" footprint (flexible components) before the tip's
    posture_values: int = 9        # values per flexible component across its range (plus the nominal posture)


@dataclass(frozen=True)
class FlexibleRange:
    """A flexible task component (Sec. IV) and the range the search samples it in."""

    name: str
    lower: float
    upper: float


@dataclass
class Lead:
    """The lead path: surface coordinates of its points, from the start to the goal, and the search progress."""

    points: np.ndarray             # (k, 2) surface coordinates
    tips: np.ndarray               # (k, 3) tip positions on the surface
    length_m: float
    free_cells: int
    checked_cells: int
    spread: np.ndarray             # (k,) m: standard deviation of the samples around each point
    reach: np.ndarray              # (k,) m: a vertex this close to a point has reached it
    width: np.ndarray              # (k,) m: distance from each point to the nearest blocked cell (inf: none near)
    footprint: str = "robot"       # what a free cell holds: "robot" (nominal posture), "posture" or "tip"
    progress: int = 0              # index of the farthest lead point the tree has reached
    # footprint "posture": how many flexible components it varied (L), the range [lower, upper] of each at every
    # lead point in which a tried posture fits (k, L, 2), and where the nominal posture does not fit (k,)
    posture_level: int = 0
    posture_range: np.ndarray | None = None
    needs_posture: np.ndarray | None = None

    def flexible_range(self, j: int) -> np.ndarray | None:
        """(L, 2) range of the flexible components to sample at lead point j, or None (no posture lead)."""
        return None if self.posture_range is None else self.posture_range[j]

    def update(self, tip: np.ndarray) -> None:
        """Advance the progress when a new vertex's tip reaches lead points beyond it."""
        ahead = slice(self.progress, None)
        close = np.flatnonzero(np.linalg.norm(self.tips[ahead] - tip, axis=1) <= self.reach[ahead])
        if close.size:
            self.progress += int(close[-1])

    def sample(self, rng: np.random.Generator, config: GuideConfig) -> int:
        """Index of a lead point a little ahead of the progress (at most `lookahead` metres along the lead)."""
        ahead = np.cumsum(np.linalg.norm(np.diff(self.tips[self.progress:], axis=0), axis=1))
        steps = 1 + int(np.searchsorted(ahead, config.lookahead))
        return min(len(self.points) - 1, self.progress + int(rng.integers(0, steps + 1)))

    def narrow(self, j: int, config: GuideConfig) -> bool:
        """Whether lead point j lies in a passage narrower than the spread (config.narrow on)."""
        return config.narrow == "on" and self.width[j] < config.spread

    def direction(self, j: int, metric: np.ndarray) -> np.ndarray:
        """Unit tangent of the lead at point j, in surface coordinates scaled by `metric` (m per unit)."""
        k = min(j, len(self.points) - 2)
        d = (self.points[k + 1] - self.points[k]) * metric
        norm = np.linalg.norm(d)
        return d / norm if norm > 0 else d


class _TipFootprint:
    """Validity of the tip sphere alone (with the safety margin) at surface coordinates s: the fallback lead where
    the robot's nominal posture does not pass and a posture change, found by the closed-loop search, may."""

    def __init__(self, loop: ClosedLoop):
        self.loop = loop
        self.surface = loop.scenario.tip_surface

    def free(self, s: np.ndarray) -> bool:
        return tip_obstruction(self.loop.scenario, self.surface.point(s), self.loop.checker.margin) is None


@dataclass(frozen=True)
class _Posture:
    """Flexible components held at fixed values (the controller's task space enlarged by them)."""

    names: tuple[str, ...]
    values: np.ndarray

    def guess(self, q: np.ndarray) -> np.ndarray:
        """q with the vehicle moved to the posture's height and tilted to its pitch and roll (the settling finds the
        arm and the rest)."""
        q = q.copy()
        current = euler_zyx(RobotModel.base_rotation(q), np.zeros(3))[0]
        angles = dict(zip(("base_roll", "base_pitch", "base_yaw"), current))
        for name, value in zip(self.names, self.values):
            if name == "base_height":
                q[2] = value
            else:
                angles[name] = value
        if any(name != "base_height" for name in self.names):     # a height alone keeps q's rotation bit for bit
            q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(angles["base_roll"], angles["base_pitch"],
                                                        angles["base_yaw"])).coeffs()
        return q


class _Footprint:
    """Validity of the robot at rest with its tip at surface coordinates s, from rigidly moved rest states, at the
    nominal posture (posture None) or with some flexible components held at given values."""

    def __init__(self, loop: ClosedLoop, start_q: np.ndarray, start_s: np.ndarray, posture: _Posture | None = None):
        self.loop = loop
        self.surface = loop.scenario.tip_surface
        self.start_q = start_q
        self.start_s = start_s
        self.posture = posture
        self._templates: dict[float, tuple[np.ndarray, np.ndarray] | None] = {}   # by angle (a plane: one)
        self._free: dict[tuple[float, float], bool] = {}

    def _rest(self, s_ref: np.ndarray, guess: np.ndarray | None) -> np.ndarray:
        # Settled to 1e-4 (m/s, rad/s) rather than 1e-8: a footprint does not need the start state's precision,
        # and this is most of the lead's cost.
        tip = self.surface.point(s_ref)
        if self.posture is None:
            return self.loop.rest_state(tip, guess=guess, speed_tolerance=1e-4).q
        space = self.loop.task_space
        with self.loop.switching_task_space(space):
            for name in self.posture.names:
                space = space.with_extra(name)
            self.loop.set_task_space(space)
            return self.loop.rest_state(tip, guess=guess, speed_tolerance=1e-4, extras=self.posture.values).q

    def _template(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """A rest configuration and its surface coordinates, valid to move rigidly to s: on a plane the start's
        (at the nominal posture) or one solved there; on a cylinder or a corner one per angle or profile position
        (the cells of a grid column share theirs), solved there."""
        plane = isinstance(self.surface, PlaneSurface)
        if plane and self.posture is None:
            return self.start_q, self.start_s
        key = 0.0 if plane else float(s[1])
        if key not in self._templates:
            s_ref = self.start_s.copy() if plane else np.array([self.start_s[0], s[1]])
            # From the solved angle nearest to this one. The first one from the default guess, not from the start
            # configuration: the lead then does not depend on how exactly the start was measured (a node's start
            # comes from odom and joint_states); a posture's first one from the start moved to that posture.
            solved = [(abs(angle - key), t[0]) for angle, t in self._templates.items() if t is not None]
            guess = min(solved, key=lambda pair: pair[0])[1].copy() if solved else None
            if guess is None and self.posture is not None:
                guess = self.posture.guess(self.start_q)
            try:
                q = self._rest(s_ref, guess)
                # A template outside the joint limits or near a singularity makes every cell it serves blocked.
                self._templates[key] = (q, s_ref) if self.loop.arm_problem(q) is None else None
            except StartStateError:
                self._templates[key] = None
        return self._templates[key]

    def displacement(self, s: np.ndarray) -> np.ndarray:
        """The rigid move (world, 3) of the rest configuration serving s to s: the vehicle of a posture held at a
        height stands this much higher at s than at its template."""
        if isinstance(self.surface, PlaneSurface):
            return self.surface.point(s) - self.surface.point(self.start_s)
        return (s[0] - self.start_s[0]) * self.surface.axis

    def free(self, s: np.ndarray) -> bool:
        key = (float(s[0]), float(s[1]))
        if key not in self._free:      # the posture footprint asks again where this one found no path
            self._free[key] = self._check(s)
        return self._free[key]

    def _check(self, s: np.ndarray) -> bool:
        template = self._template(s)
        if template is None:
            return False
        q_ref, s_ref = template
        q = q_ref.copy()
        if not isinstance(self.surface, PlaneSurface):     # invariant along its axis (a cylinder, a corner)
            q[:3] += (s[0] - s_ref[0]) * self.surface.axis
        else:
            q[:3] += self.surface.point(s) - self.surface.point(s_ref)
        # The rigid move keeps the template's joint limits and manipulability (checked with the template).
        return self.loop.contact_problem(q) is None


class _PostureFootprint:
    """Validity of the robot at rest at s in its nominal posture or in one of a few postures of the first L
    flexible components (values spanning their ranges, the nominal one first): a cell is free when one fits."""

    def __init__(self, nominal: _Footprint, flexible: tuple[FlexibleRange, ...], values: int):
        self.flexible = flexible
        names = tuple(f.name for f in flexible)
        grids = [np.linspace(f.lower, f.upper, values) for f in flexible]
        self.values = np.array(list(itertools.product(*grids)))          # (P, L) the postures tried
        self.nominal = nominal
        loop, start_q, start_s = nominal.loop, nominal.start_q, nominal.start_s
        self.footprints = [_Footprint(loop, start_q, start_s, _Posture(names, v)) for v in self.values]

    def free(self, s: np.ndarray) -> bool:
        return self.nominal.free(s) or any(f.free(s) for f in self.footprints)

    def range_at(self, s: np.ndarray) -> np.ndarray:
        """(L, 2) span of the postures that fit at s; the whole ranges where the nominal posture fits (the search
        is then free to choose) or nothing tried fits (the start and goal cells, validated elsewhere). Not wider
        than the values that fit: the band that fits may end anywhere between a value that fits and the next one,
        and a motion needs the margin inside it."""
        return self.span(s, np.array([f.free(s) for f in self.footprints]), self.nominal.free(s))

    def span(self, s: np.ndarray, mask: np.ndarray, nominal_free: bool) -> np.ndarray:
        """range_at from the verdicts of the postures (mask) and of the nominal posture at s. A posture's height is
        that of its template, which the footprint moves rigidly to s: at s it is higher by the move's z (a wall's
        tip climbing 0.3 m lifts the vehicle of every posture by 0.3 m)."""
        lower = np.array([f.lower for f in self.flexible])
        upper = np.array([f.upper for f in self.flexible])
        if nominal_free or not mask.any():
            return np.stack([lower, upper], axis=1)
        fit = self.values[mask].copy()
        for k, f in enumerate(self.flexible):
            if f.name == "base_height":
                fit[:, k] = np.clip(fit[:, k] + self.nominal.displacement(s)[2], f.lower, f.upper)
        return np.stack([fit.min(axis=0), fit.max(axis=0)], axis=1)


def _grid_step(surface, config: GuideConfig, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Cell size per surface coordinate, coarsened so that the grid has at most max_cells cells."""
    step = np.full(2, config.cell_size)
    if isinstance(surface, CylinderSurface):
        step[1] = config.cell_size / surface.radius
    # A small region (a pipe's angle range) still gets enough cells to show its passages.
    step = np.minimum(step, (upper - lower) / config.min_cells_per_axis)
    cells = np.prod(np.ceil((upper - lower) / step))
    if cells > config.max_cells:
        step *= math.sqrt(cells / config.max_cells)
    return step


def compute_lead(loop: ClosedLoop, start_q: np.ndarray, start_s: np.ndarray, goal_s: np.ndarray,
                 lower: np.ndarray, upper: np.ndarray, config: GuideConfig = GuideConfig(),
                 budget: float = math.inf, flexible: tuple[FlexibleRange, ...] = ()) -> Lead | None:
    """A* from the start's cell to the goal's over the free cells of the task region: free for the robot at its
    nominal posture, or where that finds no path, in one of the postures of the `flexible` components the search
    may vary (module docstring), or for the tip alone; None if there is no path, or if it takes longer than
    `budget` seconds (the search then samples uniformly)."""
    surface = loop.scenario.tip_surface
    grid = _Grid(surface, config, lower, upper)
    deadline = time.perf_counter() + budget
    nominal = _Footprint(loop, start_q, start_s)
    footprints = [("robot", nominal)]
    if config.posture == "on":
        footprints += [("posture", _PostureFootprint(nominal, flexible[:level], config.posture_values))
                       for level in range(1, len(flexible) + 1)]
    footprints.append(("tip", _TipFootprint(loop)))
    checked = 0
    for name, footprint in footprints:
        lead = _lead_over(grid, footprint, start_s, goal_s, config, deadline)
        if isinstance(lead, Lead):
            lead.footprint = name
            lead.checked_cells += checked
            if name == "posture":
                _add_postures(lead, footprint)
            return lead
        checked += lead
        if time.perf_counter() > deadline:
            return None
    return None


def _add_postures(lead: Lead, footprint: _PostureFootprint) -> None:
    lead.posture_level = len(footprint.flexible)
    lead.posture_range = np.array([footprint.range_at(p) for p in lead.points])
    lead.needs_posture = np.array([not footprint.nominal.free(p) for p in lead.points])
    lead.needs_posture[[0, -1]] = False         # the start and the goal rest at their own postures


def _lead_over(grid: "_Grid", footprint, start_s: np.ndarray, goal_s: np.ndarray, config: GuideConfig,
               deadline: float) -> "Lead | int":
    """The lead over the cells `footprint` holds free, or the number of cells checked when there is none."""
    surface = grid.surface
    free: dict[tuple[int, int], bool] = {}

    def is_free(c) -> bool:
        if c not in free:
            free[c] = footprint.free(grid.centre(c))
        return free[c]

    start_c, goal_c = grid.cell_of(start_s), grid.cell_of(goal_s)
    free[start_c] = free[goal_c] = True        # start and goal states are validated elsewhere
    parent = _astar(grid, start_c, goal_c, is_free, config.wall_penalty, deadline)
    if parent is None:
        return len(free)
    cells = []
    c = goal_c
    while c is not None:
        cells.append(c)
        c = parent[c]
    points = np.array([grid.centre(c) for c in reversed(cells)])
    points[0], points[-1] = start_s, goal_s
    tips = surface.point(points)
    width = np.array([_free_width(grid, c, free, config.spread) for c in reversed(cells)])
    spread, reach = np.full(len(cells), config.spread), np.full(len(cells), config.reach)
    if config.narrow == "on":
        # In a passage narrower than the spread, samples around the lead would mostly fall on the walls, and a
        # vertex beside the passage would count as having passed it: both scale with the free width there.
        cell = float(np.min(grid.step * grid.metric))
        spread = np.clip(0.5 * width, 0.5 * cell, config.spread)
        reach = np.clip(width, cell, config.reach)
    return Lead(points=points, tips=tips, length_m=float(np.sum(np.linalg.norm(np.diff(tips, axis=0), axis=1))),
                free_cells=sum(free.values()), checked_cells=len(free), spread=spread, reach=reach, width=width)


def _free_width(grid: "_Grid", c: tuple[int, int], free: dict, radius: float) -> float:
    """Distance [m, surface metric] from cell c's centre to the nearest blocked cell's edge within `radius` of
    it (inf when there is none: the region's border does not count, the task region bounds the samples). Only
    the cells A* checked count: it checked every neighbour of the cells it expanded, so a passage's walls next
    to the lead are known, and checking more cells would cost more than the lead itself on a fine grid."""
    reach = np.ceil(radius / (grid.step * grid.metric)).astype(int)
    best = math.inf
    for i in range(c[0] - reach[0], c[0] + reach[0] + 1):
        for j in range(c[1] - reach[1], c[1] + reach[1] + 1):
            if free.get((i, j), True):
                continue
            gap = np.maximum(np.abs(np.array([i - c[0], j - c[1]])) - 0.5, 0.0) * grid.step * grid.metric
            best = min(best, float(np.linalg.norm(gap)))
    return best


class _Grid:
    """The cells of the task region in surface coordinates, with the surface's metric (arc length on a cylinder)."""

    def __init__(self, surface, config: GuideConfig, lower: np.ndarray, upper: np.ndarray):
        self.surface = surface
        self.lower = lower
        self.step = _grid_step(surface, config, lower, upper)
        self.shape = np.maximum(1, np.ceil((upper - lower) / self.step).astype(int))
        self.metric = np.array([1.0, surface.radius if isinstance(surface, CylinderSurface) else 1.0])

    def cell_of(self, s) -> tuple[int, int]:
        return tuple(int(v) for v in np.clip(np.floor((np.asarray(s) - self.lower) / self.step), 0, self.shape - 1))

    def centre(self, c) -> np.ndarray:
        return self.lower + (np.asarray(c) + 0.5) * self.step

    def inside(self, i: int, j: int) -> bool:
        return 0 <= i < self.shape[0] and 0 <= j < self.shape[1]

    def length(self, di: int, dj: int) -> float:
        return float(np.hypot(di * self.step[0] * self.metric[0], dj * self.step[1] * self.metric[1]))


def _astar(grid: _Grid, start_c, goal_c, is_free, wall_penalty: float, deadline: float) -> dict | None:
    """Parents of the cells on the shortest path (8-connected) to the goal's cell, or None (no path, or past the
    deadline). A move out of a cell next to a blocked one costs `wall_penalty` times more, so that the lead keeps
    off the walls where there is room: the closed loop tracks a lead through the middle of a corridor more easily."""
    def h(c):
        return float(np.linalg.norm((np.asarray(c) - goal_c) * grid.step * grid.metric))

    moves = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
    cost = {start_c: 0.0}
    parent: dict[tuple[int, int], tuple[int, int] | None] = {start_c: None}
    heap = [(h(start_c), start_c)]
    closed: set[tuple[int, int]] = set()
    while heap:
        _, c = heapq.heappop(heap)
        if c in closed:
            continue
        if c == goal_c:
            return parent
        if time.perf_counter() > deadline:
            return None
        closed.add(c)
        inside = [(c[0] + di, c[1] + dj, di, dj) for di, dj in moves if grid.inside(c[0] + di, c[1] + dj)]
        factor = wall_penalty if any(not is_free((i, j)) for i, j, _, _ in inside) else 1.0
        for i, j, di, dj in inside:
            n = (i, j)
            if n in closed or not is_free(n):
                continue
            g = cost[c] + factor * grid.length(di, dj)
            if g < cost.get(n, math.inf):
                cost[n] = g
                parent[n] = c
                heapq.heappush(heap, (g + h(n), n))
    return None
