"""Point clouds into the live scene: voxelized into one coal OcTree obstacle, the robot's own points filtered out.

In the manner of MoveIt's occupancy map (octomap): a cloud in `world` (or already placed there from the sensor's
frame) is cut to `max_range` from the sensor's origin, the points within the robot's collision shapes grown by
`padding` are dropped (the self filter: the robot must not become its own obstacle), the rest voxelized at
`resolution` (the centres of the occupied cells of a grid aligned on the world origin) and kept as ONE obstacle,
an `octree` (coal.makeOctree of those centres) that replaces the previous cloud's; in the collision model that
object is split by 1 m cubes (`VoxelCloud.tiles`, one OcTree obstacle each) for the broad phase. A cloud of more than
`max_points` points is decimated (every k-th point) to at most that many; one of more than `REFUSE_FACTOR` x
`max_points` is refused (CloudError, nothing changes).

Unlike MoveIt (moveit2#2161) the cloud is taken while the robot moves: the self filter places the robot at its
state at the cloud's stamp (the caller's job), and every plan and check reads the scene's latest cloud.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

REFUSE_FACTOR = 10          # clouds above REFUSE_FACTOR x max_points are refused, not decimated
TILE = 1.0                  # m: side of the cubes a cloud's OcTree is split by (one obstacle each)


class CloudError(ValueError):
    """A cloud refused (its size, its values); str() says why."""


@dataclass(frozen=True)
class CloudConfig:
    """How clouds become the scene's occupancy (planner_node's point_cloud_* parameters)."""
    resolution: float = 0.02        # m: voxel side (the OcTree's resolution)
    max_range: float = 5.0          # m from the sensor's origin; points farther are dropped (0: no limit)
    padding: float = 0.03           # m: the self filter's growth of every robot shape
    max_points: int = 300_000       # decimated above this many points; refused above REFUSE_FACTOR x

    def __post_init__(self):
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise ValueError(f"resolution must be > 0, got {self.resolution}")
        if not (self.max_range >= 0 and self.padding >= 0 and self.max_points > 0):
            raise ValueError("max_range and padding must be >= 0, max_points > 0")


@dataclass(frozen=True)
class VoxelCloud:
    """Occupied voxels: their centres (n, 3) [m] in the owner's frame and their side; `geometry()` the coal OcTree
    (built once, not pickled: a search process rebuilds it from the centres)."""
    centres: np.ndarray = field(repr=False)
    resolution: float
    _tree: dict = field(default_factory=dict, compare=False, repr=False)

    def geometry(self) -> coal.OcTree:
        tree = self._tree.get("tree")
        if tree is None:
            tree = self._tree["tree"] = coal.makeOctree(np.ascontiguousarray(self.centres, dtype=float),
                                                        float(self.resolution))
        return tree

    def tiles(self, size: float = TILE) -> tuple["VoxelCloud", ...]:
        """The voxels split by cubes of `size` m aligned on the origin (one VoxelCloud each, in the same frame), so
        that the collision checker's broad phase gathers only the tiles near the robot: one OcTree of a whole room
        costs milliseconds per exact distance (coal), a tile a fraction of it."""
        tiles = self._tree.get(("tiles", size))
        if tiles is None:
            keys = np.floor(np.asarray(self.centres) / size).astype(np.int64)
            _, inverse = np.unique(keys, axis=0, return_inverse=True)
            inverse = inverse.ravel()
            order = np.argsort(inverse, kind="stable")
            bounds = np.searchsorted(inverse[order], np.arange(inverse.max() + 2)) if len(inverse) else [0]
            tiles = tuple(VoxelCloud(np.asarray(self.centres)[order[bounds[k]:bounds[k + 1]]], self.resolution)
                          for k in range(len(bounds) - 1))
            self._tree[("tiles", size)] = tiles
        return tiles

    def __getstate__(self):
        return {"centres": self.centres, "resolution": self.resolution, "_tree": {}}

    def __setstate__(self, state):
        for key, value in state.items():
            object.__setattr__(self, key, value)

    def __len__(self) -> int:
        return len(self.centres)


def voxelize(points: np.ndarray, resolution: float) -> np.ndarray:
    """Centres of the grid cells (side `resolution`, aligned on the origin) that hold at least one point."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if not len(points):
        return np.zeros((0, 3))
    cells = np.unique(np.floor(points / resolution).astype(np.int64), axis=0)
    return (cells + 0.5) * resolution


class SelfFilter:
    """Which points lie within the robot's collision shapes grown by a padding, at a configuration: boxes (grown
    by the padding on each side), spheres, capsules, cylinders, each tested exactly in its own frame."""

    def __init__(self, robot):
        self.robot = robot
        self._data = robot.create_data()
        model = robot.model
        self._frames = [model.getFrameId(spec.link) for spec in robot.collision_shapes]
        self.specs = robot.collision_shapes

    def placements(self, q: np.ndarray) -> list[pin.SE3]:
        pin.forwardKinematics(self.robot.model, self._data, np.asarray(q, dtype=float))
        pin.updateFramePlacements(self.robot.model, self._data)
        return [self._data.oMf[f] * spec.placement for f, spec in zip(self._frames, self.specs)]

    def inside(self, q: np.ndarray, points: np.ndarray, padding: float) -> np.ndarray:
        """Boolean mask of the points (n, 3) in world within some robot shape + padding at q."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        hit = np.zeros(len(points), dtype=bool)
        for spec, placement in zip(self.specs, self.placements(q)):
            local = (points - placement.translation) @ placement.rotation     # R^T (p - t), row-wise
            if spec.kind == "box":
                inside = np.all(np.abs(local) <= 0.5 * np.asarray(spec.dims) + padding, axis=1)
            elif spec.kind == "sphere":
                inside = np.einsum("ij,ij->i", local, local) <= (spec.dims[0] + padding) ** 2
            elif spec.kind == "capsule":
                r, length = spec.dims
                axial = np.clip(local[:, 2], -0.5 * length, 0.5 * length)
                d = local - np.stack([np.zeros_like(axial), np.zeros_like(axial), axial], axis=1)
                inside = np.einsum("ij,ij->i", d, d) <= (r + padding) ** 2
            else:                                                            # cylinder
                r, length = spec.dims
                inside = ((local[:, 0] ** 2 + local[:, 1] ** 2 <= (r + padding) ** 2)
                          & (np.abs(local[:, 2]) <= 0.5 * length + padding))
            hit |= inside
        return hit


@dataclass
class CloudReport:
    """What became of a cloud's points (logged by the node, and in the results)."""
    received: int = 0
    finite: int = 0
    decimated_to: int = 0           # 0: not decimated
    in_range: int = 0
    self_filtered: int = 0          # dropped by the self filter
    voxels: int = 0

    def __str__(self) -> str:
        decimated = f", decimated to {self.decimated_to}" if self.decimated_to else ""
        return (f"{self.received} points{decimated}: {self.finite} finite, {self.in_range} within range, "
                f"{self.self_filtered} on the robot dropped, {self.voxels} voxels")


def cloud_voxels(points: np.ndarray, origin: np.ndarray, q: np.ndarray | None, config: CloudConfig,
                 self_filter: SelfFilter | None) -> tuple[VoxelCloud, CloudReport]:
    """The occupancy of a cloud given in world: (VoxelCloud in world, its report); CloudError when refused.

    `origin`: the sensor's origin in world (the range is counted from it); `q`: the robot's configuration at the
    cloud's stamp (None: no self filter)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    report = CloudReport(received=len(points))
    if len(points) > REFUSE_FACTOR * config.max_points:
        raise CloudError(f"{len(points)} points, more than {REFUSE_FACTOR} x point_cloud_max_points "
                         f"({config.max_points}): refused (decimate it at the source)")
    if len(points) > config.max_points:
        stride = -(-len(points) // config.max_points)
        points = points[::stride]
        report.decimated_to = len(points)
    points = points[np.isfinite(points).all(axis=1)]
    report.finite = len(points)
    if config.max_range > 0:
        d = points - np.asarray(origin, dtype=float)
        points = points[np.einsum("ij,ij->i", d, d) <= config.max_range ** 2]
    report.in_range = len(points)
    if self_filter is not None and q is not None and len(points):
        inside = self_filter.inside(q, points, config.padding)
        report.self_filtered = int(inside.sum())
        points = points[~inside]
    centres = voxelize(points, config.resolution)
    report.voxels = len(centres)
    return VoxelCloud(centres, float(config.resolution)), report
