"""Collision checking of the robot against the scene with coal through Pinocchio's GeometryModel.

Robot shapes (vehicle body, link capsules, tip sphere) come from the robot YAML; obstacles (boxes, cylinders,
spheres, capsules, triangle meshes, half-spaces) from the scenario. Every robot-obstacle pair is checked,
except the tool tip against the inspection surface: that contact is the task (its distance is the task error,
checked separately), every other contact is a collision. `enable_contact` is set on every request: with
coal's default a pose 20 mm in penetration was reported free (docs/toolchain.md).

Safety margin: with `clearance` c > 0 every robot shape must also stay c away from every obstacle,
except the shapes of the tool's link against the inspection surface (the tip touches it by the task and link 2
ends 20-30 mm above it): a pair closer than c but not touching is a `clearance` violation. The margin is
coal's `security_margin` on the request of each such pair.

Broad phase: only the obstacles near the robot are checked. Bounded obstacles are binned in a uniform grid of their
world AABBs (spatial hashing); a check gathers the obstacles whose AABB lies within `reach + clearance +
cache_radius` of the lattice point nearest the vehicle origin (reach bounds the distance of every robot shape from
it; a cubic lattice of spacing 2 cache_radius / sqrt(3), so that the vehicle is within `cache_radius` of that
point), and keeps the set per lattice point: a planner's extensions start from vertices all over the scene, and come
back to the same places. The narrow phase is Pinocchio's computeCollisions on a geometry model of the robot, the
unbounded obstacles, the inspection surface and that set (models are cached per set), so an obstacle far from the
robot costs nothing. The pairs keep the order of the full model (robot shape, then obstacle, then the self-collision
pairs) and the first touching pair is reported, so the verdicts are the pairwise check's."""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from aerial_cap_planner.core.model.robot import CollisionShapeSpec, RobotModel

OBSTACLE_KINDS = ("box", "cylinder", "sphere", "capsule", "mesh", "plane")


@dataclass(frozen=True)
class TriangleMesh:
    """A triangle mesh in its own frame, already scaled: vertices (n, 3) [m], triangles (m, 3) indices."""
    source: Path
    scale: tuple[float, float, float]
    vertices: np.ndarray = field(repr=False)
    triangles: np.ndarray = field(repr=False)

    @staticmethod
    def load(path: Path, scale=(1.0, 1.0, 1.0)) -> "TriangleMesh":
        """Read STL, OBJ or DAE with coal's MeshLoader (assimp)."""
        model = coal.MeshLoader().load(str(path), np.asarray(scale, dtype=float))
        vertices = np.array([model.vertex(i) for i in range(model.num_vertices)], dtype=float)
        triangles = np.array([[model.tri_indices(i)[k] for k in range(3)] for i in range(model.num_tris)],
                             dtype=np.int64)
        return TriangleMesh(Path(path), tuple(float(s) for s in scale), vertices, triangles)

    def geometry(self) -> coal.BVHModelOBBRSS:
        model = coal.BVHModelOBBRSS()
        model.beginModel(len(self.triangles), len(self.vertices))
        model.addVertices(self.vertices)
        model.addTriangles(self.triangles)
        model.endModel()
        return model


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle in the world frame. Boxes have `size` (x, y, z); cylinders and capsules (radius, length)
    along their local z; spheres (radius,); meshes a `mesh`; planes are the solid half-space
    {p | normal . p <= offset}, optionally with two in-plane `axes` for the surface coordinates."""
    name: str
    kind: str                       # one of OBSTACLE_KINDS
    placement: pin.SE3              # world pose of the shape's frame (identity for planes)
    size: tuple[float, ...] = ()
    normal: np.ndarray | None = None
    offset: float = 0.0
    inspection: bool = False
    mesh: TriangleMesh | None = None
    axes: np.ndarray | None = None  # planes: (2, 3) unit in-plane axes (e1, e2), or None for the default rule
    voxels: object = None           # kind `octree` (live scene's point clouds): a point_cloud.VoxelCloud

    def geometry(self) -> coal.CollisionGeometry:
        if self.kind == "octree":
            return self.voxels.geometry()
        if self.kind == "box":
            return coal.Box(*self.size)
        if self.kind == "cylinder":
            return coal.Cylinder(*self.size)
        if self.kind == "sphere":
            return coal.Sphere(self.size[0])
        if self.kind == "capsule":
            return coal.Capsule(*self.size)
        if self.kind == "mesh":
            return self.mesh.geometry()
        return coal.Halfspace(np.asarray(self.normal, dtype=float), float(self.offset))

    @property
    def bounded(self) -> bool:
        return self.kind != "plane"

    def surface_triangles(self, segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
        """The surface of a sphere, capsule or mesh as triangles in the obstacle's frame: (vertices (n, 3),
        triangles (m, 3)); for drawing (figures, markers), the collision model uses the exact shape."""
        if self.kind == "mesh":
            return self.mesh.vertices, self.mesh.triangles
        if self.kind == "sphere":
            return _capsule_triangles(self.size[0], 0.0, segments)
        if self.kind == "capsule":
            return _capsule_triangles(self.size[0], self.size[1], segments)
        raise ValueError(f"no triangle surface for a {self.kind}")


def _capsule_triangles(radius: float, length: float, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """A capsule along z (a sphere when length is 0) as a latitude-longitude triangle grid."""
    rings = segments // 2 + 1                      # latitudes per hemisphere, pole to equator
    latitudes = np.linspace(0.0, np.pi / 2, rings)
    rows = []
    for sign in (1.0, -1.0):                       # top hemisphere down to its equator, then the bottom one
        for lat in (latitudes if sign > 0 else latitudes[::-1]):
            z = sign * (radius * np.cos(lat) + length / 2)
            rows.append((radius * np.sin(lat), z))
    angles = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    vertices = np.array([[r * np.cos(a), r * np.sin(a), z] for r, z in rows for a in angles])
    triangles = []
    for i in range(len(rows) - 1):
        for j in range(segments):
            a, b = i * segments + j, i * segments + (j + 1) % segments
            c, d = a + segments, b + segments
            triangles += [(a, c, b), (b, c, d)]
    return vertices, np.array(triangles, dtype=np.int64)


def robot_geometry(spec: CollisionShapeSpec) -> coal.CollisionGeometry:
    if spec.kind == "box":
        return coal.Box(*spec.dims)
    if spec.kind == "sphere":
        return coal.Sphere(spec.dims[0])
    if spec.kind == "capsule":
        return coal.Capsule(*spec.dims)
    return coal.Cylinder(*spec.dims)


@dataclass(frozen=True)
class Contact:
    """A violated pair at one configuration: `collision` (touching) or `clearance` (closer than the margin)."""
    kind: str
    pair: tuple[str, str]
    distance: float        # signed distance of the pair [m] (0 reported for touching pairs)
    clearance: float       # the margin in force [m]

    def __str__(self) -> str:
        if self.kind == "collision":
            return f"{self.pair[0]} touches {self.pair[1]}"
        return f"{self.pair[0]} within {self.distance:.3f} m of {self.pair[1]} (clearance {self.clearance:.3f} m)"


class ObstacleGrid:
    """Spatial hashing of axis-aligned boxes: cell -> indices of the boxes overlapping it. `near` costs the cells
    it visits and the boxes found there, whatever the number of boxes elsewhere (or, for a radius of many cells,
    one comparison per box; either once per cell and radius)."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray, cell: float):
        self.lower, self.upper, self.cell = np.asarray(lower), np.asarray(upper), float(cell)
        self.cells: dict[tuple[int, int, int], list[int]] = {}
        self._lower_index, self._upper_index = self._index(self.lower), self._index(self.upper)
        for i, (lo, hi) in enumerate(zip(self._lower_index, self._upper_index)):
            for key in _cell_range(lo, hi):
                self.cells.setdefault(key, []).append(i)
        # (cell of the query point, radius) -> sorted indices of the boxes in the cells a query from anywhere in
        # that cell can reach: visiting the cells was a third of a planning query's time on `maze`.
        self._around: dict[tuple[int, int, int, float], np.ndarray] = {}

    def _index(self, points: np.ndarray) -> np.ndarray:
        return np.floor(np.asarray(points) / self.cell).astype(np.int64)

    def near(self, point: np.ndarray, radius: float) -> tuple[int, ...]:
        """Indices (sorted) of the boxes within `radius` of `point`."""
        c = self._index(point)
        key = (int(c[0]), int(c[1]), int(c[2]), float(radius))
        candidates = self._around.get(key)
        if candidates is None:
            # A point in cell c reaches, within radius, only cells c - k .. c + k (k = ceil(radius / cell)): the
            # boxes overlapping one of them. Visiting the cells costs about 1.5 us a cell in Python, comparing every
            # box's cell range with them at once about 0.1 us a box: the cheaper is taken (free_many's radius of 4
            # cells: 729 cells, 385 us a call against 70 us on the 400-column hall; a query's 27 cells among 1006
            # boxes: 49 us against 96 us).
            k = math.ceil(radius / self.cell)
            if 16 * (2 * k + 1) ** 3 > len(self.lower):
                inside = np.all((self._lower_index <= c + k) & (self._upper_index >= c - k), axis=1)
                candidates = np.flatnonzero(inside).astype(np.int64)
            else:
                found: set[int] = set()
                for cell in _cell_range(c - k, c + k):
                    found.update(self.cells.get(cell, ()))
                candidates = np.array(sorted(found), dtype=np.int64)
            self._around[key] = candidates
        if candidates.size == 0:
            return ()
        gap = np.maximum(np.maximum(self.lower[candidates] - point, point - self.upper[candidates]), 0.0)
        return tuple(candidates[np.einsum("ij,ij->i", gap, gap) <= radius * radius].tolist())


def _cell_range(lo, hi):
    for i in range(int(lo[0]), int(hi[0]) + 1):
        for j in range(int(lo[1]), int(hi[1]) + 1):
            for k in range(int(lo[2]), int(hi[2]) + 1):
                yield i, j, k


@dataclass
class _LocalModel:
    """The geometry model of the robot and some of the obstacles, its pairs in the full model's order."""
    model: pin.GeometryModel
    margin_data: pin.GeometryData      # requests with the pairs' security margins
    contact_data: pin.GeometryData     # the same pairs, margin 0
    clearance_data: pin.GeometryData   # signed distances of the pairs the clearance applies to (the others inactive)
    pairs: list[tuple[str, str]]
    margined: bool                     # whether the clearance applies to any pair (clearance_data has one)


class CollisionChecker:
    """Constant geometry (like pin.GeometryModel) plus its own workspace; one checker per thread.

    `clearance` [m] is the safety margin (0: contact only); `broad_phase=False` checks every pair at every
    call (the reference the broad phase is tested against)."""

    MAX_CACHED_MODELS = 256
    MAX_GRID_CELLS = 4096      # an obstacle spanning more cells is checked at every call

    def __init__(self, robot: RobotModel, obstacles: tuple[Obstacle, ...], clearance: float = 0.0,
                 broad_phase: bool = True, cache_radius: float = 0.25):
        if clearance < 0:
            raise ValueError(f"clearance must be >= 0, got {clearance}")
        self.robot = robot
        self.obstacles = tuple(obstacles)
        self.margin = float(clearance)
        self.cache_radius = float(cache_radius)
        self._data = robot.create_data()
        self._robot_objects = []
        model = robot.model
        for spec in robot.collision_shapes:
            frame = model.frames[model.getFrameId(spec.link)]
            self._robot_objects.append(pin.GeometryObject(spec.name, frame.parentJoint, model.getFrameId(spec.link),
                                                          frame.placement * spec.placement, robot_geometry(spec)))
        tip_joint = {obj.parentJoint for obj, spec in zip(self._robot_objects, robot.collision_shapes)
                     if spec.tool_tip}
        # shapes of the tool's link touch or nearly touch the inspection surface by the task: contact only
        self._tool_shape = [obj.parentJoint in tip_joint for obj in self._robot_objects]
        self._obstacle_objects = [pin.GeometryObject(o.name, 0, 0, o.placement, o.geometry()) for o in self.obstacles]
        self.reach = _reach(robot, self._robot_objects)
        radius = self.reach + self.margin + self.cache_radius
        cell = max(radius, 0.5)
        always, lower, upper, gridded = [], [], [], []
        for i, (obstacle, obj) in enumerate(zip(self.obstacles, self._obstacle_objects)):
            box = _world_aabb(obj) if obstacle.bounded and not obstacle.inspection else None
            # unbounded, inspected, huge (more than MAX_GRID_CELLS cells) or no broad phase: checked at every call
            if (box is None or not broad_phase or not math.isfinite(self.reach)
                    or np.prod(np.floor(box[1] / cell) - np.floor(box[0] / cell) + 1) > self.MAX_GRID_CELLS):
                always.append(i)
            else:
                gridded.append(i)
                lower.append(box[0])
                upper.append(box[1])
        self._gridded = np.array(gridded, dtype=np.int64)
        self._grid = ObstacleGrid(np.array(lower), np.array(upper), cell) if gridded else None
        self._always = tuple(sorted(always))
        self._query_radius = radius
        self._models: OrderedDict[tuple[int, ...], _LocalModel] = OrderedDict()
        self._center: tuple[float, float, float] | None = None
        self._local: _LocalModel = self._model(self._always)
        self._lattice = 2.0 * self.cache_radius / math.sqrt(3.0)
        self._key: tuple[int, int, int] | None = None
        self._gathered: dict[tuple[int, int, int], tuple[int, ...]] = {}   # lattice point -> its obstacles

    def with_inspection(self, names) -> "CollisionChecker":
        """The same checker with the obstacles named in `names` inspection surfaces too, which the tip may touch
        (a scene of several surfaces flags its default one only: a mission starts on any of them)."""
        names = set(names)
        obstacles = tuple(replace(o, inspection=o.inspection or o.name in names) for o in self.obstacles)
        return CollisionChecker(self.robot, obstacles, clearance=self.margin, cache_radius=self.cache_radius)

    @property
    def geometry_model(self) -> pin.GeometryModel:
        """Every obstacle (drawing, replay tools, the pairwise reference): built on first use, as it costs seconds
        with a thousand obstacles (a live scene rebuilds the checker at every change)."""
        return self._model(tuple(range(len(self.obstacles)))).model

    @property
    def pair_names(self) -> list[tuple[str, str]]:
        return self._model(tuple(range(len(self.obstacles)))).pairs

    # ------------------------------------------------------------------ local models
    def _candidates(self, position: np.ndarray, radius: float) -> tuple[int, ...]:
        if self._grid is None:
            return self._always
        near = self._gridded[list(self._grid.near(position, radius))]
        return tuple(sorted(self._always + tuple(near.tolist())))

    def _model(self, selected: tuple[int, ...]) -> _LocalModel:
        cached = self._models.get(selected)
        if cached is not None:
            self._models.move_to_end(selected)
            return cached
        gm = pin.GeometryModel()
        ids = [gm.addGeometryObject(obj) for obj in self._robot_objects]
        obstacle_ids = {i: gm.addGeometryObject(self._obstacle_objects[i]) for i in selected}
        pairs, margins = [], []
        for r, spec in enumerate(self.robot.collision_shapes):
            for i in selected:
                obstacle = self.obstacles[i]
                if spec.tool_tip and obstacle.inspection:
                    continue
                gm.addCollisionPair(pin.CollisionPair(ids[r], obstacle_ids[i]))
                pairs.append((spec.name, obstacle.name))
                margins.append(None if obstacle.inspection and self._tool_shape[r] else self.margin)
        names = [spec.name for spec in self.robot.collision_shapes]
        for a, b in self.robot.self_collision:
            gm.addCollisionPair(pin.CollisionPair(ids[names.index(a)], ids[names.index(b)]))
            pairs.append((a, b))
            margins.append(None)
        margin_data, contact_data, clearance_data = (pin.GeometryData(gm) for _ in range(3))
        for k, margin in enumerate(margins):
            for data in (margin_data, contact_data):
                data.collisionRequests[k].enable_contact = True
            margin_data.collisionRequests[k].security_margin = margin or 0.0
            clearance_data.activeCollisionPairs[k] = margin is not None
        for data in (margin_data, contact_data, clearance_data):
            for request in data.distanceRequests:
                request.enable_signed_distance = True
        local = _LocalModel(gm, margin_data, contact_data, clearance_data, pairs,
                            any(m is not None for m in margins))
        self._models[selected] = local
        if len(self._models) > self.MAX_CACHED_MODELS:
            self._models.popitem(last=False)
        return local

    def _local_model(self, q: np.ndarray) -> _LocalModel:
        if self._grid is None:
            return self._local
        # Plain floats: math.dist on numpy slices was a third of a check's cost (a check is ~6 us).
        h = self._lattice
        x, y, z = q[:3].tolist()
        key = (math.floor(x / h + 0.5), math.floor(y / h + 0.5), math.floor(z / h + 0.5))
        if key != self._key:
            self._key = key
            self._center = (key[0] * h, key[1] * h, key[2] * h)
            selected = self._gathered.get(key)
            if selected is None:
                selected = self._gathered[key] = self._candidates(np.array(self._center), self._query_radius)
            self._local = self._model(selected)
        return self._local

    # ------------------------------------------------------------------ queries
    def check(self, q: np.ndarray) -> Contact | None:
        """The first violated pair at q: touching (`collision`) or, with a clearance, closer than it
        (`clearance`); None when q keeps every pair free (and clear)."""
        local = self._local_model(q)
        model, data = self.robot.model, self._data
        if not pin.computeCollisions(model, data, local.model, local.margin_data, q, True):
            return None
        if self.margin > 0.0:
            if pin.computeCollisions(model, data, local.model, local.contact_data, q, True):
                return Contact("collision", _first_hit(local, local.contact_data), 0.0, self.margin)
            k = _first_index(local.margin_data)
            result = pin.computeDistance(local.model, local.margin_data, k)
            return Contact("clearance", local.pairs[k], float(result.min_distance), self.margin)
        return Contact("collision", _first_hit(local, local.margin_data), 0.0, 0.0)

    def free_many(self, qs: np.ndarray, tile: float = 1.0) -> np.ndarray:
        """Whether each configuration of `qs` (n, nq) keeps every pair free and clear: `check(q) is None` for each
        (the same verdicts), with one local model per cube of vehicle positions `tile` m on a side instead of one
        per `cache_radius` of motion. For many configurations spread over a region (the geometric lead's
        free-space grid, core/planning/lead_cache.py), where check() would gather its obstacles every few."""
        qs = np.asarray(qs, dtype=float)
        free = np.zeros(len(qs), dtype=bool)
        if not len(qs):
            return free
        keys = np.floor(qs[:, :3] / tile).astype(np.int64)
        groups, inverse = np.unique(keys, axis=0, return_inverse=True)
        # Every robot point is within reach of the vehicle origin, which is within half a diagonal of the cube's
        # centre: the obstacles within that radius of the centre are a superset of those any q of it can touch.
        radius = self.reach + self.margin + 0.5 * math.sqrt(3.0) * tile
        model, data = self.robot.model, self._data
        inverse = inverse.ravel()
        order = np.argsort(inverse, kind="stable")
        bounds = np.searchsorted(inverse[order], np.arange(len(groups) + 1))
        for g, key in enumerate(groups):
            local = self._model(self._candidates((key + 0.5) * tile, radius))
            for k in order[bounds[g]:bounds[g + 1]]:
                free[k] = not pin.computeCollisions(model, data, local.model, local.margin_data, qs[k], True)
        return free

    def free_translated(self, q: np.ndarray, offsets: np.ndarray, tile: float = 3.0) -> np.ndarray:
        """`free_many` of q with its vehicle moved by each of `offsets` (n, 3): the same verdicts, for a rigid move
        of one configuration (the lead's footprints). Pairs whose verdict the move cannot change are checked once:
        the self-collision pairs, and those with an obstacle checked at every call (not in the broad-phase grid)
        that is a plane parallel to every offset (a floor under a move along it). The other pairs are checked only
        where the shape's box, grown by the margin, meets the obstacle's box (beyond, the distance exceeds the
        margin), each by coal with the request the pair has in `check`: at a position of the hall of 400 columns
        about 1 pair instead of 62, and no local model built."""
        q = np.asarray(q, dtype=float)
        offsets = np.asarray(offsets, dtype=float).reshape(-1, 3)
        free = np.ones(len(offsets), dtype=bool)
        if not len(offsets):
            return free
        invariant = [i for i in self._always if self.obstacles[i].kind == "plane"
                     and float(np.max(np.abs(offsets @ np.asarray(self.obstacles[i].normal, dtype=float)))) <= 1e-12]
        fixed = self._model(tuple(invariant))        # the robot, its self-collision pairs and those planes
        if pin.computeCollisions(self.robot.model, self._data, fixed.model, fixed.margin_data, q, True):
            return ~free
        placements = fixed.margin_data.oMg[:len(self._robot_objects)]      # updated by computeCollisions
        specs = self.robot.collision_shapes
        shapes = []
        for r, (obj, placement) in enumerate(zip(self._robot_objects, placements)):
            box = coal.CollisionObject(obj.geometry, coal.Transform3s(placement.rotation, placement.translation))
            box.computeAABB()
            shapes.append((obj.geometry, placement.rotation.copy(), placement.translation.copy(),
                           np.array(box.getAABB().min_), np.array(box.getAABB().max_)))
        shape_lower = np.array([s[3] for s in shapes]) - self.margin - 1e-9
        shape_upper = np.array([s[4] for s in shapes]) + self.margin + 1e-9
        moving = [i for i in self._always if i not in invariant]
        lower = np.full((len(self.obstacles), 3), -np.inf)        # obstacles' boxes (unbounded: everything)
        upper = np.full((len(self.obstacles), 3), np.inf)
        if self._grid is not None:
            lower[self._gridded], upper[self._gridded] = self._grid.lower, self._grid.upper
        for i in moving:
            box = _world_aabb(self._obstacle_objects[i])
            if box is not None:
                lower[i], upper[i] = box
        # Per margin: a request without contacts, whose "collision" is reliable (a few us; GJK alone), then for a
        # "free" check's (enable_contact, EPA: 46 us for a vehicle in a column, but with the default request a pose
        # 20 mm in penetration was reported free).
        requests = {}
        for margin in {self.margin, 0.0}:
            requests[margin] = []
            for contact in (False, True):
                request = coal.CollisionRequest()
                request.enable_contact = contact
                request.security_margin = margin
                requests[margin].append(request)
        tool_tip = [spec.tool_tip for spec in specs]
        placed: dict[int, tuple] = {}            # obstacle -> its geometry and coal transform
        result = coal.CollisionResult()
        keys = np.floor((q[:3] + offsets) / tile).astype(np.int64)
        groups, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        order = np.argsort(inverse, kind="stable")
        bounds = np.searchsorted(inverse[order], np.arange(len(groups) + 1))
        radius = self.reach + self.margin + 0.5 * math.sqrt(3.0) * tile
        for g, key in enumerate(groups):
            cells = order[bounds[g]:bounds[g + 1]]
            near = () if self._grid is None else self._grid.near((key + 0.5) * tile, radius)
            candidates = np.array(self._gridded[list(near)].tolist() + moving, dtype=np.int64)
            if not len(candidates):
                continue
            d = offsets[cells][:, None, None, :]                               # (cells, 1, 1, 3)
            meets = np.all((shape_lower[None, :, None] + d <= upper[candidates][None, None])
                           & (shape_upper[None, :, None] + d >= lower[candidates][None, None]), axis=-1)
            tested = np.nonzero(meets)
            for c, r, i in zip(cells[tested[0]].tolist(), tested[1].tolist(), candidates[tested[2]].tolist()):
                if not free[c] or (tool_tip[r] and self.obstacles[i].inspection):
                    continue
                o = placed.get(i)
                if o is None:
                    o = placed[i] = (self._obstacle_objects[i].geometry, coal.Transform3s(
                        self._obstacle_objects[i].placement.rotation, self._obstacle_objects[i].placement.translation))
                geometry, rotation, translation = shapes[r][:3]
                quick, full = requests[0.0 if self.obstacles[i].inspection and self._tool_shape[r] else self.margin]
                pose = coal.Transform3s(rotation, translation + offsets[c])
                if (coal.collide(geometry, pose, o[0], o[1], quick, result)
                        or coal.collide(geometry, pose, o[0], o[1], full, result)):
                    free[c] = False
                    result.clear()
        return free

    def first_collision(self, q: np.ndarray) -> tuple[str, str] | None:
        """The first touching pair at configuration q (the margin ignored), or None when q is collision-free."""
        local = self._local_model(q)
        if not pin.computeCollisions(self.robot.model, self._data, local.model, local.contact_data, q, True):
            return None
        return _first_hit(local, local.contact_data)

    def clearance_at(self, q: np.ndarray) -> tuple[float, tuple[str, str]]:
        """The smallest distance over the pairs the margin applies to (every robot shape against every obstacle,
        the tip and the tool's link against the inspection surface excepted; negative in penetration), exact
        whatever the distance, and the pair attaining it."""
        local = self._local_model(q)
        distance, pair = self._min_distance(local, q)
        if self._grid is None:
            return distance, pair
        # Every obstacle nearer than the one found lies within reach + distance of the vehicle; the local model holds
        # every obstacle within _query_radius of its centre, hence within _query_radius - |q - centre| of q.
        needed = self.reach + max(distance, 0.0)
        if needed <= self._query_radius - math.dist(q[:3].tolist(), self._center):
            return distance, pair
        if math.isinf(needed):          # no obstacle within the local radius: the nearest may be anywhere
            wider = self._model(tuple(range(len(self.obstacles))))
        else:
            # The radius rounded up (a superset of obstacles, the same minimum): the grid's and the models' caches
            # then serve the next samples.
            step = 0.25 * self._grid.cell
            wider = self._model(self._candidates(np.asarray(q[:3], dtype=float), step * math.ceil(needed / step)))
        if wider is not local:
            distance, pair = self._min_distance(wider, q)
        return distance, pair

    def _min_distance(self, local: _LocalModel, q: np.ndarray) -> tuple[float, tuple[str, str]]:
        if not local.margined:
            return math.inf, ("", "")
        pin.updateGeometryPlacements(self.robot.model, self._data, local.model, local.clearance_data, q)
        k = pin.computeDistances(local.model, local.clearance_data)      # the nearest active pair
        return float(local.clearance_data.distanceResults[k].min_distance), local.pairs[k]

    def clearance(self, q: np.ndarray) -> tuple[float, tuple[str, str]]:
        """Minimum distance over all checked pairs (negative in penetration) and the pair that attains it."""
        full = self._model(tuple(range(len(self.obstacles))))
        pin.updateGeometryPlacements(self.robot.model, self._data, full.model, full.contact_data, q)
        pin.computeDistances(full.model, full.contact_data)
        distances = np.array([r.min_distance for r in full.contact_data.distanceResults])
        k = int(np.argmin(distances))
        return float(distances[k]), full.pairs[k]


def _first_index(data: pin.GeometryData) -> int:
    for k, result in enumerate(data.collisionResults):
        if result.isCollision():
            return k
    raise RuntimeError("computeCollisions reported a collision but no pair holds one")


def _first_hit(local: _LocalModel, data: pin.GeometryData) -> tuple[str, str]:
    return local.pairs[_first_index(data)]


def _world_aabb(obj: pin.GeometryObject) -> tuple[np.ndarray, np.ndarray] | None:
    placement = obj.placement
    collision_object = coal.CollisionObject(obj.geometry, coal.Transform3s(placement.rotation,
                                                                           placement.translation))
    collision_object.computeAABB()
    box = collision_object.getAABB()
    lower, upper = np.array(box.min_), np.array(box.max_)
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
        return None
    return lower, upper


def _reach(robot: RobotModel, objects: list[pin.GeometryObject]) -> float:
    """An upper bound on the distance from the vehicle origin (q[:3]) to any point of any robot shape, whatever the
    joint angles: along the chain of revolute joints, the sum of the joint offsets, plus the shape's own extent."""
    model = robot.model
    reach = 0.0
    for obj in objects:
        joint = obj.parentJoint
        chain = 0.0
        while joint > 1:
            if not model.joints[joint].shortname().startswith("JointModelR"):
                return math.inf       # a prismatic joint: no bound; every obstacle is then near
            chain += float(np.linalg.norm(model.jointPlacements[joint].translation))
            joint = model.parents[joint]
        geometry = obj.geometry
        geometry.computeLocalAABB()
        extent = float(np.linalg.norm(obj.placement.translation + obj.placement.rotation @ geometry.aabb_center))
        reach = max(reach, chain + extent + float(geometry.aabb_radius))
    return reach


def tip_obstruction(scenario, tip: np.ndarray, margin: float = 0.0) -> str | None:
    """Name of an obstacle (other than the inspection surface) that the tip sphere at `tip`, grown by `margin`,
    touches; None when it touches none."""
    sphere = coal.Sphere(max(scenario.tip_radius, 1e-3) + margin)
    placement = coal.Transform3s(np.eye(3), np.asarray(tip, dtype=float))
    for obstacle in scenario.obstacles:
        if obstacle.inspection:
            continue
        request, result = coal.CollisionRequest(), coal.CollisionResult()
        pose = coal.Transform3s(obstacle.placement.rotation, obstacle.placement.translation)
        if coal.collide(sphere, placement, obstacle.geometry(), pose, request, result):
            return obstacle.name
    return None
