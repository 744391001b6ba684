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
   Where that grid finds no path (on a plane, `posture_solve` on), the rest postures of all L components solved at
   the template's tip (`solved_postures`: a band a few centimetres high falls between the grid's values), and
   one of them held through the passage (`_PostureFootprint.held`: the union of postures makes a cell free when any
   fits, so that neighbouring cells may be free only in postures no motion joins).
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
from aerial_cap_planner.core.planning.search_space import EULER_INDEX, euler_zyx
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
    posture_solve: str = "on"      # on: where no posture of that grid passes, the rest postures solved (below)
    posture_height_step: float = 0.01   # m: the solved postures' height step ...
    posture_angle_step: float = 0.02    # rad: ... and tilt step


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
    postures_solved: bool = False  # the postures solved at rest (solved_postures), not a grid over the ranges
    posture_choices: list | None = None   # with them: per lead point the (k_j, L) postures the search may take,
    posture_held: np.ndarray | None = None  # and (k, L) the one it holds there (NaN rows: free to choose)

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


def rigid_displacement(surface, s_from: np.ndarray, s_to: np.ndarray) -> np.ndarray:
    """The rigid move (world, 3) of a rest configuration with its tip at s_from that the lead's footprints make to
    s_to: on a plane the translation between the tip points, on a cylinder or a corner the axial one."""
    if isinstance(surface, PlaneSurface):
        return surface.point(np.asarray(s_to, dtype=float)) - surface.point(np.asarray(s_from, dtype=float))
    return (s_to[0] - s_from[0]) * surface.axis


def rigid_rate(surface, sd: np.ndarray) -> np.ndarray:
    """The world velocity (3) of the rigid move `rigid_displacement` makes for surface rates sd: on a plane the tip's
    velocity, on a cylinder or a corner the axial one."""
    if isinstance(surface, PlaneSurface):
        return surface.point(np.zeros(2), np.asarray(sd, dtype=float), np.zeros(2))[1]
    return sd[0] * surface.axis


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
        return rigid_displacement(self.surface, self.start_s, s)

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
    flexible components (values spanning their ranges, the nominal one first): a cell is free when one fits.
    `solved` (values, rest configurations): the postures `solved_postures` found instead of the grid."""

    def __init__(self, nominal: _Footprint, flexible: tuple[FlexibleRange, ...], values: int,
                 solved: tuple[np.ndarray, list[np.ndarray]] | None = None):
        self.flexible = flexible
        names = tuple(f.name for f in flexible)
        self.nominal = nominal
        loop, start_q, start_s = nominal.loop, nominal.start_q, nominal.start_s
        self.solved = solved is not None
        if solved is None:
            grids = [np.linspace(f.lower, f.upper, values) for f in flexible]
            self.values = np.array(list(itertools.product(*grids)))          # (P, L) the postures tried
            self.footprints = [_Footprint(loop, start_q, start_s, _Posture(names, v)) for v in self.values]
            return
        self.values = solved[0].reshape(-1, len(flexible))
        self.footprints = []
        for v, q in zip(self.values, solved[1]):
            footprint = _Footprint(loop, start_q, start_s, _Posture(names, v))
            footprint._templates[0.0] = (q, start_s.copy())      # a plane's one template, solved already
            self.footprints.append(footprint)
        # where the nominal posture fits, the search may choose among the rest postures and the nominal one:
        # their span, not the component's range (a wall's height range covers every tip height of the region)
        self._nominal_values = _measure(names, start_q)
        self._manipulability: np.ndarray | None = None

    def free(self, s: np.ndarray) -> bool:
        return self.nominal.free(s) or any(f.free(s) for f in self.footprints)

    def range_at(self, s: np.ndarray) -> np.ndarray:
        """(L, 2) span of the postures that fit at s; the whole ranges where the nominal posture fits (the search
        is then free to choose) or nothing tried fits (the start and goal cells, validated elsewhere); with solved
        postures the span of `choices`. Not wider than the values that fit: the band that fits may end anywhere
        between a value that fits and the next one, and a motion needs the margin inside it."""
        return self.span(s, np.array([f.free(s) for f in self.footprints]), self.nominal.free(s))

    def choices(self, s: np.ndarray, mask: np.ndarray, nominal_free: bool) -> np.ndarray:
        """(k, L) the solved postures the search may take at s (their heights moved there, as in `span`): those that
        fit, with the nominal one where it fits too; where nothing fits (the start and goal cells, validated
        elsewhere), all of them and the nominal one. A wall's postures that fit form thin bands (the vehicle in front
        of an obstacle's face or above it), whose span holds mostly postures that do not."""
        fit = self.values[mask] if mask.any() or nominal_free else self.values
        if nominal_free or not mask.any():
            fit = np.vstack([fit, self._nominal_values[None]])
        return self._moved(s, fit)

    def slack(self, s: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Per solved posture, how far from invalid it rests at s, relative to each bound: the smallest of (clearance
        - margin) / margin and (manipulability - limit) / limit; -inf where it does not fit (mask False)."""
        loop = self.nominal.loop
        robot, margin = loop.plant_model, max(loop.checker.margin, 1e-3)
        data = robot.create_data()
        out = np.full(len(self.footprints), -np.inf)
        for k in np.flatnonzero(mask):
            q = self.footprints[k]._templates[0.0][0].copy()
            q[:3] += self.nominal.displacement(s)
            if self._manipulability is None:
                self._manipulability = np.array([robot.arm_manipulability(data, f._templates[0.0][0])
                                                 for f in self.footprints])
            w_min = robot.limits.manipulability
            out[k] = min((loop.checker.clearance_at(q)[0] - loop.checker.margin) / margin,
                         (self._manipulability[k] - w_min) / max(w_min, 1e-9))
        return out

    def held(self, points: np.ndarray, masks: np.ndarray, needs: np.ndarray) -> np.ndarray:
        """(k, L) the posture the search holds at each lead point (NaN rows: free to choose among `choices`). The
        union of the postures makes a cell free when any fits, so that two cells of the lead may be free only in
        postures that no motion joins (a vehicle in front of an obstacle's face, and above it): the passage is held
        in one posture, the solved posture that fits at every lead point needing one with the largest smallest
        slack there (a small optimization over the solved postures), and the search holds it wherever it fits
        along the lead (it takes it up before the passage and keeps it after). None fitting them all: the posture of
        largest slack at each such point."""
        held = np.full((len(points), len(self.flexible)), np.nan)
        need = np.flatnonzero(needs)
        if not need.size:
            return held
        slack = np.array([self.slack(points[j], masks[j]) for j in need])        # (n, P)
        through = np.min(slack, axis=0)
        if np.isfinite(through.max()):
            k = int(np.argmax(through))
            for j in range(len(points)):
                if masks[j][k] or needs[j]:
                    held[j] = self._moved(points[j], self.values[k][None])[0]
            return held
        for j, row in zip(need, slack):
            if np.isfinite(row.max()):
                held[j] = self._moved(points[j], self.values[int(np.argmax(row))][None])[0]
        return held

    def _moved(self, s: np.ndarray, values: np.ndarray) -> np.ndarray:
        values = values.copy()
        for k, f in enumerate(self.flexible):
            if f.name == "base_height":
                values[:, k] = np.clip(values[:, k] + self.nominal.displacement(s)[2], f.lower, f.upper)
        return values

    def span(self, s: np.ndarray, mask: np.ndarray, nominal_free: bool) -> np.ndarray:
        """range_at from the verdicts of the postures (mask) and of the nominal posture at s. A posture's height is
        that of its template, which the footprint moves rigidly to s: at s it is higher by the move's z (a wall's
        tip climbing 0.3 m lifts the vehicle of every posture by 0.3 m)."""
        lower = np.array([f.lower for f in self.flexible])
        upper = np.array([f.upper for f in self.flexible])
        if self.solved:
            fit = self.choices(s, mask, nominal_free)
        elif nominal_free or not mask.any():
            return np.stack([lower, upper], axis=1)
        else:
            fit = self._moved(s, self.values[mask])
        return np.stack([fit.min(axis=0), fit.max(axis=0)], axis=1)


def _measure(names: tuple[str, ...], q: np.ndarray) -> np.ndarray:
    """The values of the flexible components `names` on configuration q (height; Z-Y-X Euler angles)."""
    angles = euler_zyx(RobotModel.base_rotation(q), np.zeros(3))[0]
    return np.array([q[2] if name == "base_height" else angles[EULER_INDEX[name]] for name in names])


MAX_SOLVED_ANGLES = 64     # angle combinations of the solved postures, at most (the step grows beyond)
PROBE_STEPS = 12           # height steps walked through invalid rests before one valid is met, per direction


def solved_postures(nominal: _Footprint, flexible: tuple[FlexibleRange, ...], config: GuideConfig
                    ) -> tuple[np.ndarray, list[np.ndarray]]:
    """The postures of the flexible components (Sec. IV) at which the robot rests validly, within joint limits and
    away from singularities (the collisions are the cells' business), with its tip at the template's point on a
    plane (the rigid move then carries each one to every cell): the angles on a grid of `posture_angle_step`
    (multiples of it within their ranges, coarsened beyond MAX_SOLVED_ANGLES combinations); for each, the heights
    walked in `posture_height_step` up and down from the one the controller's null space rests the vehicle at
    with those angles held, through up to PROBE_STEPS invalid rests until valid ones are met, and on while they
    stay valid and within the height's range. Where a posture fits only in a band a few centimetres high, a grid
    across the component's whole range misses it (a wall's height range spans every tip height of the region).
    Returns the values (P, L) in the order of `flexible` and the rest configurations."""
    names = tuple(f.name for f in flexible)
    loop, start_q, start_s = nominal.loop, nominal.start_q, nominal.start_s
    height = names.index("base_height") if "base_height" in names else None
    angles = [f for f in flexible if f.name != "base_height"]
    step = config.posture_angle_step
    while math.prod(math.floor(f.upper / step) - math.ceil(f.lower / step) + 1 for f in angles) > MAX_SOLVED_ANGLES:
        step *= 1.5
    grids = [np.arange(math.ceil(f.lower / step - 1e-9), math.floor(f.upper / step + 1e-9) + 1) * step
             for f in angles]
    angle_names = tuple(f.name for f in angles)
    values, rests = [], []

    def rest(posture: _Posture, guess: np.ndarray) -> np.ndarray | None:
        try:
            return _Footprint(loop, start_q, start_s, posture)._rest(start_s, guess)
        except StartStateError:
            return None

    def keep(v: np.ndarray, q: np.ndarray) -> None:
        values.append(v)
        rests.append(q)

    for combo in itertools.product(*grids):
        combo = np.array(combo, dtype=float)
        posture = _Posture(angle_names, combo)
        q_free = rest(posture, posture.guess(start_q)) if angle_names else start_q
        if q_free is None:
            continue
        if height is None:
            if loop.arm_problem(q_free) is None:
                keep(combo, q_free)
            continue
        f = flexible[height]
        for direction in (1.0, -1.0):
            guess, met, k = q_free, False, 0 if direction > 0 else 1
            while True:
                h = q_free[2] + direction * k * config.posture_height_step
                k += 1
                if not f.lower <= h <= f.upper:
                    break
                v = np.insert(combo, height, h)
                q = rest(_Posture(names, v), guess)
                ok = q is not None and abs(q[2] - h) < 1e-3 and loop.arm_problem(q) is None
                if ok:
                    keep(v, q)
                    guess, met = q, True
                elif met or k > PROBE_STEPS or q is None:
                    break
    return np.array(values, dtype=float).reshape(-1, len(flexible)), rests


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
    # each footprint made when it is tried (the solved postures cost rest solves a lead found earlier never needs)
    footprints = [("robot", lambda: nominal)]
    if config.posture == "on":
        footprints += [("posture", lambda level=level: _PostureFootprint(nominal, flexible[:level],
                                                                         config.posture_values))
                       for level in range(1, len(flexible) + 1)]
        if solves_postures(surface, flexible, config):
            footprints.append(("posture", lambda: _PostureFootprint(nominal, flexible, config.posture_values,
                                                                    solved_postures(nominal, flexible, config))))
    footprints.append(("tip", lambda: _TipFootprint(loop)))
    checked = 0
    for name, make in footprints:
        footprint = make()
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


def solves_postures(surface, flexible: tuple[FlexibleRange, ...], config: GuideConfig) -> bool:
    """Whether the lead solves the rest postures where its grid of postures found no path: posture_solve on, a
    flexible component to vary, and a plane (one template per posture, moved rigidly to every cell; a cylinder's
    columns would each need their own solve of every posture)."""
    return config.posture_solve == "on" and bool(flexible) and isinstance(surface, PlaneSurface)


def _add_postures(lead: Lead, footprint: _PostureFootprint) -> None:
    lead.posture_level = len(footprint.flexible)
    lead.postures_solved = footprint.solved
    lead.posture_range = np.array([footprint.range_at(p) for p in lead.points])
    lead.needs_posture = np.array([not footprint.nominal.free(p) for p in lead.points])
    lead.needs_posture[[0, -1]] = False         # the start and the goal rest at their own postures
    if footprint.solved:
        masks = np.array([[f.free(p) for f in footprint.footprints] for p in lead.points]).reshape(
            len(lead.points), len(footprint.footprints))
        lead.posture_choices = [footprint.choices(p, m, footprint.nominal.free(p))
                                for p, m in zip(lead.points, masks)]
        lead.posture_held = footprint.held(lead.points, masks, lead.needs_posture)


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
