"""The geometric lead at scale: free-space grids built once per scene and robot, and a compiled A* over them.

The reference lead (`guide.compute_lead`, `--lead reference`) runs A* in Python and checks each cell it meets on
demand, one collision check through the checker's broad phase per cell, for every query: on a hall of 400 columns
(`core/scene/halls.py`) that was most of a query's planning time, and it grows with the area A* explores. Here
(`--lead fast`, the default) everything that depends only on the scene, the robot and the margin is computed once
per scene and kept in memory for the process (every query, leg, benchmark run and the planner node's search
worker that plans in the same scene):

* the grid of the task region (the reference's cells, `guide._Grid`, but not coarsened below 0.2 m on large
  plants: up to `FAST_MAX_CELLS` cells);
* the rest configurations the footprints move rigidly (`guide._Footprint`: on a plane the robot at rest at the
  scenario's start, on a cylinder or a corner one per grid column), solved once;
* per footprint (the robot at its nominal posture, each posture of the flexible components the lead tries, the
  solved rest postures on a plane, `guide.solved_postures`, the tip sphere) the free-space grid: every cell checked
  with the robot moved rigidly there, the moves of one rest configuration at once
  (`CollisionChecker.free_translated`, the same verdicts as `check`: the obstacles gathered once per BATCH_TILE
  of vehicle positions, the pairs the move cannot change checked once, the others only where their boxes meet;
  0.3-0.5 s CPU instead of 0.6-0.8 s on the 400-column hall, 0.66 s instead of 1.74 s on 1000), and which cells
  are next to a blocked one (the wall penalty);

A scene that differs from a cached one only in some bounded obstacles (a live scene's ADD, REMOVE, MOVE of
anything but the inspected surface and planes) starts from that one's grids: only the cells where the robot (its
vehicle within the checker's reach plus the margin) or the tip sphere can touch a changed obstacle, before or after
the change, are checked again (`SceneLead.updated`); the others keep their verdicts, which no pair changed.

A query then costs an A* over those grids (numba, warmed up with the closed loop), and the free width of the cells
along its path. The A* is bounded to a corridor: first over a coarse grid (blocks of `COARSE` x `COARSE` cells,
a block free when any of its cells is), then over the fine cells within `CORRIDOR` blocks of the coarse path,
and only if that corridor holds no path over the whole grid; its cost then grows with the length of the path, not
with the area of the plant. The lead is the reference's in everything else (footprints tried in the same order,
the same spread, reach and posture ranges); it differs where the reference's on-demand checks left cells unknown
(the free width counts every blocked cell, not only those A* met) and where equal-cost paths are ordered
differently. Sec. VI of the paper samples uniformly; the lead only biases the samples (guide.py).
"""
from __future__ import annotations

import copy
import hashlib
import heapq
import math
import time
from collections import Counter, OrderedDict
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from aerial_cap_planner.core.planning.guide import (
    FlexibleRange,
    GuideConfig,
    Lead,
    _Footprint,
    _Grid,
    _PostureFootprint,
    _TipFootprint,
    solved_postures,
    solves_postures,
)
from aerial_cap_planner.core.scene.collision import _world_aabb
from aerial_cap_planner.core.scene.surfaces import PlaneSurface
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop

FAST_MAX_CELLS = 2_000_000     # the fast lead's grid is coarsened only beyond this (the reference's: 40 000)
COARSE = 4                     # fine cells per coarse cell and axis, the corridor's first search
CORRIDOR = 2                   # coarse cells either side of the coarse path that the fine search may use
MAX_SCENES = 8                 # scenes kept per process (least recently used dropped)
UPDATE_MAX_CHANGED = 16        # an update from an earlier scene for up to this many changed obstacles ...
UPDATE_MAX_SHARE = 0.25        # ... or this share of the scene's obstacles; beyond, a fresh build
BATCH_TILE = 3.0               # m: vehicle positions sharing one gathering of obstacles in the grid's build

_CACHE: OrderedDict[str, "SceneLead"] = OrderedDict()


@dataclass
class FreeGrid:
    """One footprint's cells: free (nx, ny) and whether a move out of each costs the wall penalty."""

    free: np.ndarray
    near_wall: np.ndarray
    build_s: float


@dataclass
class SceneLead:
    """What the lead needs that depends only on the scene, the robot, the margin and the region: per process."""

    key: str
    grid: _Grid
    nominal: _Footprint
    flexible: tuple[FlexibleRange, ...]
    config: GuideConfig
    loop: ClosedLoop
    grids: dict = field(default_factory=dict)        # footprint name -> FreeGrid, or list of them (postures)
    postures: dict = field(default_factory=dict)     # posture level -> _PostureFootprint
    build_s: float = 0.0                             # the footprints built so far, in all
    base_key: str = ""                               # the key of everything but the obstacles
    obstacle_keys: tuple = ()                        # one digest per obstacle, in the scenario's order
    obstacles: tuple = ()                            # the obstacles the grids were built with
    updated_cells: int = 0                           # cells checked again by the update from an earlier scene

    # ------------------------------------------------------------------ building (once per scene)
    def footprint(self, name: str, level: int = 0) -> FreeGrid:
        """The free grid of footprint `name` ("robot", "posture" at `level`, "solved": the solved postures of every
        component, "tip"), built on first use."""
        key = name if name in ("robot", "tip") else f"{name}{level}"
        if key not in self.grids:
            t0 = time.perf_counter()
            if name == "robot":
                grid = self._footprint_grid(self.nominal)
            elif name == "tip":
                grid = self._tip_grid()
            else:
                flexible = self.flexible[:level]
                solved = solved_postures(self.nominal, flexible, self.config) if name == "solved" else None
                posture = _PostureFootprint(self.nominal, flexible, self.config.posture_values, solved)
                self.postures[key] = posture
                each = [self._footprint_grid(f) for f in posture.footprints]
                self.grids[f"{key}_each"] = np.array(each, dtype=bool).reshape(len(each), *self.grid.shape)
                grid = self.footprint("robot").free | np.any(self.grids[f"{key}_each"], axis=0)
            self.grids[key] = FreeGrid(grid, _near_wall(grid), 0.0)
            seconds = time.perf_counter() - t0
            self.grids[key].build_s = seconds
            self.build_s += seconds
        return self.grids[key]

    def _centres(self) -> np.ndarray:
        g = self.grid
        i, j = np.meshgrid(np.arange(g.shape[0]), np.arange(g.shape[1]), indexing="ij")
        return g.lower + (np.stack([i, j], axis=-1) + 0.5) * g.step

    def _footprint_grid(self, footprint: _Footprint, previous: np.ndarray | None = None,
                        boxes: np.ndarray | None = None) -> np.ndarray:
        """Free cells of a footprint: its rest configurations moved rigidly to every cell (the verdicts of
        `_Footprint.free`, which checks one cell at a time), a rest configuration's moves checked at once
        (`CollisionChecker.free_translated`). With `previous` (the grid of an earlier scene) and `boxes` (k, 2, 3)
        of the obstacles that changed since: only the cells where the robot can reach into one of the boxes
        (its vehicle within the checker's reach plus the margin of a box) are checked again."""
        centres = self._centres()
        shape = tuple(self.grid.shape)
        surface = footprint.surface
        free = np.zeros(shape, dtype=bool) if previous is None else previous.copy()
        plane = isinstance(surface, PlaneSurface)
        checker = self.loop.checker
        for j in [slice(None)] if plane else range(shape[1]):
            cells = centres[:, j].reshape(-1, 2)
            template = footprint._template(cells[0])
            if template is None:
                continue
            q_ref, s_ref = template
            if plane:
                offsets = surface.point(cells) - surface.point(s_ref)
            else:
                offsets = (cells[:, 0:1] - s_ref[0]) * surface.axis
            if boxes is None:
                free[:, j] = checker.free_translated(q_ref, offsets, BATCH_TILE).reshape(free[:, j].shape)
                continue
            touched = _near_boxes(q_ref[:3] + offsets, boxes, checker.reach + checker.margin)
            if touched.any():
                column = free[:, j].reshape(-1)
                column[touched] = checker.free_translated(q_ref, offsets[touched], BATCH_TILE)
                free[:, j] = column.reshape(free[:, j].shape)
                self.updated_cells += int(touched.sum())
        return free

    def _tip_grid(self, previous: np.ndarray | None = None, boxes: np.ndarray | None = None) -> np.ndarray:
        """The tip sphere's free cells (all, or with `previous` and `boxes` those within its radius plus the margin
        of a changed obstacle's box)."""
        tip = _TipFootprint(self.loop)
        centres = self._centres().reshape(-1, 2)
        if boxes is None:
            return np.array([tip.free(s) for s in centres]).reshape(tuple(self.grid.shape))
        radius = max(self.loop.scenario.tip_radius, 1e-3) + self.loop.checker.margin
        touched = np.flatnonzero(_near_boxes(self.grid.surface.point(centres), boxes, radius))
        free = previous.copy().reshape(-1)
        free[touched] = [tip.free(centres[k]) for k in touched]
        self.updated_cells += len(touched)
        return free.reshape(tuple(self.grid.shape))

    def updated(self, loop: ClosedLoop, key: str, obstacle_keys: tuple) -> "SceneLead | None":
        """This scene's lead for `loop`'s scene, which differs from it only in some obstacles (added, removed,
        moved: the keys of the others equal): the grids built so far copied, and checked again only in the cells a
        changed obstacle (its box before or after the change) can touch. None when a changed obstacle is unbounded
        (a plane: every cell may change), and when many obstacles changed: another scene altogether (the next hall
        of a benchmark) is built faster afresh than by checking again nearly every cell against every changed box."""
        changed = _changed(self.obstacle_keys, self.obstacles, obstacle_keys, loop.scenario.obstacles)
        if len(changed) > max(UPDATE_MAX_CHANGED, UPDATE_MAX_SHARE * len(loop.scenario.obstacles)):
            return None
        boxes = []
        for obstacle in changed:
            box = _obstacle_box(obstacle)
            if box is None:
                return None
            boxes.append(box)
        boxes = np.array(boxes).reshape(-1, 2, 3)
        t0 = time.perf_counter()
        nominal = _moved_footprint(self.nominal, loop)
        entry = SceneLead(key, self.grid, nominal, self.flexible, self.config, loop, base_key=self.base_key,
                          obstacle_keys=obstacle_keys, obstacles=tuple(loop.scenario.obstacles))
        for name in sorted(self.grids, key=lambda n: (n != "robot", n)):       # the nominal grid first
            if name == "robot":
                grid = entry._footprint_grid(nominal, self.grids[name].free, boxes)
            elif name == "tip":
                grid = entry._tip_grid(self.grids[name].free, boxes)
            elif name.startswith(("posture", "solved")) and not name.endswith("_each"):
                posture = replace_footprints(self.postures[name], nominal, loop)
                entry.postures[name] = posture
                each = np.array([entry._footprint_grid(f, previous, boxes) for f, previous in
                                 zip(posture.footprints, self.grids[f"{name}_each"])])
                entry.grids[f"{name}_each"] = each
                grid = entry.grids["robot"].free | np.any(each, axis=0)
            else:
                continue
            entry.grids[name] = FreeGrid(grid, _near_wall(grid), 0.0)
        entry.build_s = time.perf_counter() - t0
        return entry

    # ------------------------------------------------------------------ a query
    def lead(self, start_s: np.ndarray, goal_s: np.ndarray, deadline: float) -> Lead | None:
        """The lead from start_s to goal_s: the footprints in the reference's order, the first with a path."""
        names = [("robot", 0)]
        if self.config.posture == "on":
            names += [("posture", level) for level in range(1, len(self.flexible) + 1)]
            if solves_postures(self.grid.surface, self.flexible, self.config):
                names.append(("solved", len(self.flexible)))
        names.append(("tip", 0))
        checked = 0
        for name, level in names:
            cells = self.footprint(name, level)
            lead = self._lead_over(cells, start_s, goal_s)
            if lead is not None:
                lead.footprint = "posture" if name == "solved" else name
                lead.checked_cells += checked
                if name in ("posture", "solved"):
                    self._add_postures(lead, f"{name}{level}")
                return lead
            checked += cells.free.size
            if time.perf_counter() > deadline:
                return None
        return None

    def _lead_over(self, cells: FreeGrid, start_s: np.ndarray, goal_s: np.ndarray) -> Lead | None:
        grid, config = self.grid, self.config
        start_c, goal_c = grid.cell_of(start_s), grid.cell_of(goal_s)
        free, near_wall = cells.free, cells.near_wall
        forced = [c for c in (start_c, goal_c) if not free[c]]
        if forced:        # start and goal states are validated elsewhere: their cells count as free
            free = free.copy()
            for c in forced:
                free[c] = True
            near_wall = _near_wall_around(free, near_wall, forced)
        d = grid.step * grid.metric
        path = corridor_astar(free, near_wall, start_c, goal_c, float(d[0]), float(d[1]), config.wall_penalty)
        if path is None:
            return None
        points = grid.lower + (path + 0.5) * grid.step
        points[0], points[-1] = start_s, goal_s
        tips = grid.surface.point(points)
        reach_cells = np.ceil(config.spread / d).astype(np.int64)
        width = _widths(~free, path, int(reach_cells[0]), int(reach_cells[1]), float(d[0]), float(d[1]))
        spread, reach = np.full(len(path), config.spread), np.full(len(path), config.reach)
        if config.narrow == "on":
            cell = float(np.min(d))
            spread = np.clip(0.5 * width, 0.5 * cell, config.spread)
            reach = np.clip(width, cell, config.reach)
        return Lead(points=points, tips=tips, length_m=float(np.sum(np.linalg.norm(np.diff(tips, axis=0), axis=1))),
                    free_cells=int(free.sum()), checked_cells=int(free.size), spread=spread, reach=reach, width=width)

    def _add_postures(self, lead: Lead, key: str) -> None:
        """Each lead point's span of the postures that fit (guide._PostureFootprint.range_at, from the grids)."""
        posture = self.postures[key]
        each = self.grids[f"{key}_each"]
        nominal = self.footprint("robot").free
        cells = [self.grid.cell_of(p) for p in lead.points]
        ranges = [posture.span(p, each[(slice(None), *c)], bool(nominal[c])) for p, c in zip(lead.points, cells)]
        lead.posture_level = len(posture.flexible)
        lead.postures_solved = posture.solved
        lead.posture_range = np.array(ranges)
        lead.needs_posture = np.array([not nominal[c] for c in cells])
        lead.needs_posture[[0, -1]] = False
        if posture.solved:
            masks = np.array([each[(slice(None), *c)] for c in cells]).reshape(len(cells), len(posture.footprints))
            lead.posture_choices = [posture.choices(p, m, bool(nominal[c]))
                                    for p, m, c in zip(lead.points, masks, cells)]
            lead.posture_held = posture.held(lead.points, masks, lead.needs_posture)


def _digest(*items) -> str:
    h = hashlib.sha256()
    for item in items:
        if isinstance(item, np.ndarray):
            h.update(np.ascontiguousarray(item, dtype=float).tobytes())
        else:
            h.update(repr(item).encode())
        h.update(b"|")
    return h.hexdigest()


def _obstacle_key(o) -> str:
    items = [o.name, o.kind, tuple(o.size), o.offset, o.inspection, np.asarray(o.placement.homogeneous)]
    for extra in (o.normal, o.axes):
        if extra is not None:
            items.append(np.asarray(extra))
    if o.mesh is not None:
        items += [np.asarray(o.mesh.vertices), np.asarray(o.mesh.triangles)]
    if getattr(o, "voxels", None) is not None:          # a live scene's point cloud (OcTree)
        items += [np.asarray(o.voxels.centres), o.voxels.resolution]
    return _digest(*items)


def scene_keys(loop: ClosedLoop, lower: np.ndarray, upper: np.ndarray, config: GuideConfig,
               flexible: tuple[FlexibleRange, ...]) -> tuple[str, str, tuple[str, ...]]:
    """The scene's key (`scene_key`), the key of everything but the obstacles, and one key per obstacle."""
    scenario = loop.scenario
    robot = scenario.robot
    base = _digest(robot.urdf, robot.collision_shapes, robot.self_collision, robot.limits, robot.gains,
                   robot.model_error, np.asarray(robot.nominal_posture),
                   loop.checker.margin, scenario.clearance, scenario.yaw, scenario.base_yaw,
                   np.asarray(scenario.start_tip), scenario.pointing, scenario.flexible, scenario.corner_length,
                   loop.simulator.config, np.asarray(lower, dtype=float), np.asarray(upper, dtype=float),
                   config.cell_size, config.min_cells_per_axis, config.posture_values, config.posture_solve,
                   config.posture_height_step, config.posture_angle_step, flexible)
    obstacles = tuple(_obstacle_key(o) for o in scenario.obstacles)
    return _digest(base, obstacles), base, obstacles


def scene_key(loop: ClosedLoop, lower: np.ndarray, upper: np.ndarray, config: GuideConfig,
              flexible: tuple[FlexibleRange, ...]) -> str:
    """A digest of everything the free grids depend on: the obstacles (shapes, poses, meshes), the inspection
    surface, the robot (URDF, collision shapes, limits, gains), the margin, the task's yaw and start, the region
    and the grid's configuration. Equal scenes loaded twice share their grids."""
    return scene_keys(loop, lower, upper, config, flexible)[0]


def scene_lead(loop: ClosedLoop, lower: np.ndarray, upper: np.ndarray, config: GuideConfig = GuideConfig(),
               flexible: tuple[FlexibleRange, ...] = ()) -> SceneLead:
    """The process's SceneLead of this scene (its grids built on first use). A scene not seen before that differs
    from a cached one only in some bounded obstacles (a live scene's change; the same robot, margin, task and
    region) starts from that one's grids, updated where the changed obstacles can touch the robot
    (`SceneLead.updated`)."""
    config = replace(config, max_cells=max(config.max_cells, FAST_MAX_CELLS))
    key, base, obstacle_keys = scene_keys(loop, lower, upper, config, flexible)
    entry = _CACHE.get(key)
    if entry is not None:
        _CACHE.move_to_end(key)
        entry.config = config          # bias, narrow, spread ...: how the lead is used, not what it is built of
        entry.loop = loop              # the checker and the controller of the caller's thread
        entry.nominal.loop = loop
        for posture in entry.postures.values():
            for footprint in posture.footprints:
                footprint.loop = loop
        return entry
    entry = None
    for earlier in reversed(_CACHE.values()):          # the most recent scene of this robot, task and region
        if earlier.base_key == base:
            entry = earlier.updated(loop, key, obstacle_keys)
            break
    if entry is None:
        surface = loop.scenario.tip_surface
        q0 = loop.rest_state(loop.scenario.start_tip).q     # the scenario's start at rest, whatever the query's start
        tip = loop.plant_model.end_effector(loop.plant_model.create_data(), q0).position
        s0 = np.asarray(loop.task_space.coordinates(tip), dtype=float)[:2]
        entry = SceneLead(key, _Grid(surface, config, np.asarray(lower, dtype=float),
                                     np.asarray(upper, dtype=float)),
                          _Footprint(loop, q0, s0), tuple(flexible), config, loop, base_key=base,
                          obstacle_keys=obstacle_keys, obstacles=tuple(loop.scenario.obstacles))
    entry.config = config
    _CACHE[key] = entry
    while len(_CACHE) > MAX_SCENES:
        _CACHE.popitem(last=False)
    return entry


def prepare_scene_lead(loop: ClosedLoop, lower: np.ndarray, upper: np.ndarray,
                       flexible: tuple[FlexibleRange, ...] = (), config: GuideConfig = GuideConfig()) -> float:
    """Build the scene's grids a query may need (the nominal posture's; with flexible components and postures on,
    those of every level's postures and, on a plane, of the solved postures too) and compile the kernels: the
    warm-up's part of the lead. Returns the seconds the scene's grids took to build, in all (also when an earlier
    call built them)."""
    warm_up_kernels()
    entry = scene_lead(loop, lower, upper, config, flexible)
    entry.footprint("robot")
    if flexible and config.posture == "on":
        for level in range(1, len(flexible) + 1):
            entry.footprint("posture", level)
        if solves_postures(entry.grid.surface, flexible, config):
            entry.footprint("solved", len(flexible))
    return entry.build_s


def clear_cache() -> None:
    """Forget every scene's grids (tests; a process that plans in many scenes keeps MAX_SCENES)."""
    _CACHE.clear()


def compute_fast_lead(loop: ClosedLoop, start_s: np.ndarray, goal_s: np.ndarray, lower: np.ndarray,
                      upper: np.ndarray, config: GuideConfig = GuideConfig(), budget: float = math.inf,
                      flexible: tuple[FlexibleRange, ...] = ()) -> tuple[Lead | None, float]:
    """The lead (`guide.compute_lead`'s contract) from the scene's cached grids, and the seconds spent building
    grids in this call (0 when the scene's were built before: by the warm-up or an earlier query)."""
    entry = scene_lead(loop, lower, upper, config, flexible)
    before = entry.build_s
    lead = entry.lead(np.asarray(start_s, dtype=float), np.asarray(goal_s, dtype=float), time.perf_counter() + budget)
    return lead, entry.build_s - before


# ---------------------------------------------------------------------------------------------- grid kernels
def _near_wall(free: np.ndarray) -> np.ndarray:
    """Cells with a blocked cell among their in-bounds 8 neighbours (outside the grid counts as free)."""
    blocked = np.pad(~free, 1, constant_values=False)
    near = np.zeros(free.shape, dtype=bool)
    nx, ny = free.shape
    for di in (0, 1, 2):
        for dj in (0, 1, 2):
            if di != 1 or dj != 1:
                near |= blocked[di:di + nx, dj:dj + ny]
    return near


def _changed(old_keys: tuple, old_obstacles: tuple, new_keys: tuple, new_obstacles: tuple) -> list:
    """The obstacles in one scene and not in the other (by key, counted: a moved obstacle is both its old and its
    new self)."""
    counts = Counter(new_keys)
    counts.subtract(old_keys)
    removed = Counter({k: -n for k, n in counts.items() if n < 0})
    added = Counter({k: n for k, n in counts.items() if n > 0})
    out = []
    for keys, obstacles, wanted in ((old_keys, old_obstacles, removed), (new_keys, new_obstacles, added)):
        for k, o in zip(keys, obstacles):
            if wanted[k] > 0:
                wanted[k] -= 1
                out.append(o)
    return out


def _obstacle_box(obstacle) -> np.ndarray | None:
    """(2, 3) world box of a bounded obstacle that is not the inspected surface; None otherwise (the surface the
    grid lies on changes with it, a plane may change any cell)."""
    if obstacle.inspection or not obstacle.bounded:
        return None
    import pinocchio as pin
    box = _world_aabb(pin.GeometryObject(obstacle.name, 0, 0, obstacle.placement, obstacle.geometry()))
    return None if box is None else np.array(box)


def _near_boxes(points: np.ndarray, boxes: np.ndarray, radius: float) -> np.ndarray:
    """Which of `points` (n, 3) lie within `radius` (plus 1e-9) of one of `boxes` (k, 2, 3)."""
    gap = np.maximum(np.maximum(boxes[None, :, 0] - points[:, None], points[:, None] - boxes[None, :, 1]), 0.0)
    return np.any(np.einsum("nkj,nkj->nk", gap, gap) <= (radius + 1e-9) ** 2, axis=1)


def _moved_footprint(footprint: _Footprint, loop: ClosedLoop) -> _Footprint:
    """A footprint for another scene of the same robot and task: its rest configurations (which depend on neither
    the obstacles nor the margin's checks) shared, its cell verdicts not."""
    moved = copy.copy(footprint)
    moved.loop = loop
    moved._free = {}
    return moved


def replace_footprints(posture: _PostureFootprint, nominal: _Footprint, loop: ClosedLoop) -> _PostureFootprint:
    """`posture` with its footprints moved to `loop`'s scene (`_moved_footprint`)."""
    moved = copy.copy(posture)
    moved.nominal = nominal
    moved.footprints = [_moved_footprint(f, loop) for f in posture.footprints]
    return moved


def _near_wall_around(free: np.ndarray, near_wall: np.ndarray, cells) -> np.ndarray:
    """near_wall recomputed in the 3 x 3 blocks around `cells` (whose freedom changed)."""
    near_wall = near_wall.copy()
    nx, ny = free.shape
    for ci, cj in cells:
        for i in range(max(0, ci - 1), min(nx, ci + 2)):
            for j in range(max(0, cj - 1), min(ny, cj + 2)):
                block = free[max(0, i - 1):i + 2, max(0, j - 1):j + 2]
                near_wall[i, j] = (block.size - int(block.sum())) - (0 if free[i, j] else 1) > 0
    return near_wall


def corridor_astar(free: np.ndarray, near_wall: np.ndarray, start: tuple[int, int], goal: tuple[int, int],
                   dx: float, dy: float, penalty: float, coarse: int = COARSE,
                   corridor: int = CORRIDOR) -> np.ndarray | None:
    """Cells (k, 2) of the lead's path from start to goal (8-connected, moves out of a cell next to a blocked one
    cost `penalty` times more), or None. A coarse search first (a block free when any of its cells is), then the
    fine one within `corridor` blocks of the coarse path; the whole grid when that finds nothing."""
    nx, ny = free.shape
    allowed = np.ones(free.shape, dtype=np.bool_)
    if coarse > 1 and nx * ny > 64 * coarse * coarse:
        cx, cy = -(-nx // coarse), -(-ny // coarse)
        padded = np.zeros((cx * coarse, cy * coarse), dtype=bool)
        padded[:nx, :ny] = free
        blocks = padded.reshape(cx, coarse, cy, coarse).any(axis=(1, 3))
        no_walls = np.zeros(blocks.shape, dtype=np.bool_)
        cpath = _astar(blocks, no_walls, start[0] // coarse, start[1] // coarse, goal[0] // coarse,
                       goal[1] // coarse, dx * coarse, dy * coarse, 1.0, np.ones(blocks.shape, dtype=np.bool_))
        if len(cpath) == 0:
            return None       # no fine path can exist where the coarse grid (any cell free) has none
        band = np.zeros(blocks.shape, dtype=np.bool_)
        for bi, bj in cpath:
            band[max(0, bi - corridor):bi + corridor + 1, max(0, bj - corridor):bj + corridor + 1] = True
        allowed = np.repeat(np.repeat(band, coarse, axis=0), coarse, axis=1)[:nx, :ny].copy()
        path = _astar(free, near_wall, start[0], start[1], goal[0], goal[1], dx, dy, penalty, allowed)
        if len(path):
            return path
        allowed = np.ones(free.shape, dtype=np.bool_)
    path = _astar(free, near_wall, start[0], start[1], goal[0], goal[1], dx, dy, penalty, allowed)
    return path if len(path) else None


@njit(cache=True)
def _astar(free, near_wall, si, sj, gi, gj, dx, dy, penalty, allowed):  # pragma: no cover - compiled
    """A* over the cells that are free and allowed; the path's cells from the start to the goal ((0, 2) if
    none). Its arrays are allocated per call (filling them costs about a millisecond per million cells)."""
    nx, ny = free.shape
    n = nx * ny
    cost = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    start = si * ny + sj
    goal = gi * ny + gj
    cost[start] = 0.0
    heap = [(math.hypot((si - gi) * dx, (sj - gj) * dy), start)]
    found = False
    while len(heap):
        _, c = heapq.heappop(heap)
        if closed[c]:
            continue
        if c == goal:
            found = True
            break
        closed[c] = True
        ci, cj = c // ny, c % ny
        factor = penalty if near_wall[ci, cj] else 1.0
        for di in range(-1, 2):
            for dj in range(-1, 2):
                if di == 0 and dj == 0:
                    continue
                ni, nj = ci + di, cj + dj
                if ni < 0 or nj < 0 or ni >= nx or nj >= ny:
                    continue
                m = ni * ny + nj
                if closed[m] or not free[ni, nj] or not allowed[ni, nj]:
                    continue
                g = cost[c] + factor * math.hypot(di * dx, dj * dy)
                if g < cost[m]:
                    cost[m] = g
                    parent[m] = c
                    heapq.heappush(heap, (g + math.hypot((ni - gi) * dx, (nj - gj) * dy), m))
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    k = 0
    c = goal
    while c != -1:
        k += 1
        c = parent[c]
    path = np.zeros((k, 2), dtype=np.int64)
    c = goal
    for t in range(k - 1, -1, -1):
        path[t, 0] = c // ny
        path[t, 1] = c % ny
        c = parent[c]
    return path


@njit(cache=True)
def _widths(blocked, path, ri, rj, dx, dy):  # pragma: no cover - compiled
    """Distance from each path cell's centre to the nearest blocked cell's edge within (ri, rj) cells (inf: none;
    guide._free_width over every cell instead of those A* checked)."""
    nx, ny = blocked.shape
    out = np.full(len(path), np.inf)
    for k in range(len(path)):
        ci, cj = path[k, 0], path[k, 1]
        best = np.inf
        for i in range(max(0, ci - ri), min(nx, ci + ri + 1)):
            for j in range(max(0, cj - rj), min(ny, cj + rj + 1)):
                if blocked[i, j]:
                    gx = max(abs(i - ci) - 0.5, 0.0) * dx
                    gy = max(abs(j - cj) - 0.5, 0.0) * dy
                    best = min(best, math.hypot(gx, gy))
        out[k] = best
    return out


def warm_up_kernels() -> None:
    """Compile (or load from numba's cache) the lead's kernels on a tiny grid."""
    free = np.ones((3, 3), dtype=np.bool_)
    _astar(free, ~free, 0, 0, 2, 2, 0.2, 0.2, 3.0, free)
    _widths(~free, np.zeros((1, 2), dtype=np.int64), 1, 1, 0.2, 0.2)
