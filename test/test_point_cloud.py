"""Point clouds into the live scene (core/scene/point_cloud.py): an OcTree of a box's voxels blocks what the box
blocks, the self filter keeps the robot's own points out, decimation and refusal, the cloud in the live scene."""
import pickle
from dataclasses import replace

import numpy as np
import pytest

from aerial_cap_planner.core.planning.task_space import hover_then_move
from aerial_cap_planner.core.scene.collision import CollisionChecker, Obstacle
from aerial_cap_planner.core.scene.live_scene import (
    LiveScene,
    Operation,
    Pose,
    Primitive,
    SceneError,
    SceneErrorCode,
    SceneObject,
    use_scene,
)
from aerial_cap_planner.core.scene.point_cloud import CloudConfig, CloudError, SelfFilter, VoxelCloud, cloud_voxels
from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop

RESOLUTION = 0.02
# pipe: a crate on top of the pipe across the tip's way from the start (-1.0, 0, 1.615) along +x; faces on the grid
CRATE_LOW, CRATE_HIGH = np.array([-0.88, -0.06, 1.60]), np.array([-0.82, 0.06, 1.72])


def box_voxels(low, high, resolution=RESOLUTION) -> np.ndarray:
    """Centres of the grid cells filling the box [low, high] (faces on the grid)."""
    axes = [np.arange(lo + resolution / 2, hi, resolution) for lo, hi in zip(low, high)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


@pytest.fixture(scope="module")
def pipe():
    scenario = replace(load_scenario("pipe"), clearance=0.0)
    loop = ClosedLoop.build(scenario)
    return scenario, loop, loop.start_state()


def crate_object(kind: str) -> SceneObject:
    centre = 0.5 * (CRATE_LOW + CRATE_HIGH)
    if kind == "box":
        return SceneObject("crate", pose=Pose(tuple(centre)),
                           primitives=(Primitive("box", tuple(CRATE_HIGH - CRATE_LOW)),))
    return SceneObject("crate", voxels=VoxelCloud(box_voxels(CRATE_LOW, CRATE_HIGH), RESOLUTION))


def test_an_octree_blocks_the_motion_a_box_of_the_same_shape_blocks(pipe):
    scenario, loop, start = pipe
    x0 = loop.search_point(scenario.start_tip)
    motions = {}
    for kind in ("box", "octree"):
        use_scene(loop, LiveScene(scenario).apply([crate_object(kind)], start.q))
        assert loop.scenario.obstacles[-1].kind == kind
        for name, target in (("through", x0 + np.array([0.3, 0.0])), ("aside", x0 + np.array([-0.3, 0.0]))):
            reference = hover_then_move(loop.task_space, x0, target, 0.1, 1.5, dt=loop.simulator.config.dt,
                                        settle=0.1)
            motions[kind, name] = loop.simulator.run(start, reference)
    for kind in ("box", "octree"):
        through = motions[kind, "through"]
        assert through.violation is not None and through.violation.kind == "collision", through.violation
        assert "crate" in through.violation.detail
        assert motions[kind, "aside"].violation is None
    # the same contact at (nearly) the same instant: the voxels tile the box exactly
    box_time = motions["box", "through"].violation.time
    assert motions["octree", "through"].violation.time == pytest.approx(box_time, abs=0.01)
    # the configurations along the blocked motion: the same verdicts from both checkers, but for grazing ones
    box_checker = CollisionChecker(scenario.robot, (Obstacle("crate", "box", Pose(tuple(
        0.5 * (CRATE_LOW + CRATE_HIGH))).se3(), size=tuple(CRATE_HIGH - CRATE_LOW)),))
    tree_checker = CollisionChecker(scenario.robot, (Obstacle("crate", "octree", Pose().se3(), voxels=VoxelCloud(
        box_voxels(CRATE_LOW, CRATE_HIGH), RESOLUTION)),))
    qs = motions["box", "aside"].q[::20]
    shifted = qs.copy()
    verdicts = []
    for dx in np.linspace(0.0, 0.6, 13):
        shifted[:, 0] = qs[:, 0] + dx
        for q in shifted:
            verdicts.append((box_checker.first_collision(q) is None, tree_checker.first_collision(q) is None))
    verdicts = np.array(verdicts)
    print(f"\n{len(verdicts)} configurations: box blocks {(~verdicts[:, 0]).sum()}, octree {(~verdicts[:, 1]).sum()}, "
          f"agree {np.mean(verdicts[:, 0] == verdicts[:, 1]):.3f}; contact at {box_time:.3f} s (box) "
          f"{motions['octree', 'through'].violation.time:.3f} s (octree)")
    assert (~verdicts[:, 0]).sum() > 10 and verdicts[:, 0].sum() > 10
    assert np.mean(verdicts[:, 0] == verdicts[:, 1]) >= 0.98


def test_the_self_filter_keeps_the_robots_points_out(pipe):
    scenario, loop, start = pipe
    q = start.q
    rng = np.random.default_rng(0)
    robot_filter = SelfFilter(scenario.robot)
    on_robot = []
    for spec, placement in zip(robot_filter.specs, robot_filter.placements(q)):
        extent = np.array(spec.dims if spec.kind == "box" else [2 * spec.dims[0]] * 2
                          + [2 * spec.dims[0] + (spec.dims[1] if len(spec.dims) > 1 else 0.0)])
        local = rng.uniform(-0.5, 0.5, size=(400, 3)) * extent
        on_robot.append(local @ placement.rotation.T + placement.translation)
    on_robot = np.concatenate(on_robot)
    on_robot = on_robot[robot_filter.inside(q, on_robot, 0.0)]          # inside the shapes themselves
    assert len(on_robot) > 500
    world = rng.uniform([-3.0, -1.5, 0.0], [3.0, 1.5, 3.0], size=(20000, 3))
    far = world[np.linalg.norm(world - q[:3], axis=1) > 1.2]
    config = CloudConfig(resolution=RESOLUTION, max_range=0.0, padding=0.03)
    cloud = np.concatenate([on_robot, far])
    voxels, report = cloud_voxels(cloud, q[:3], q, config, robot_filter)
    assert report.self_filtered >= len(on_robot) and report.received == len(cloud)
    np.testing.assert_array_equal(voxels.centres, cloud_voxels(far, q[:3], None, config, None)[0].centres)
    assert not robot_filter.inside(q, voxels.centres, 0.0).any()
    # the robot is free in the filtered cloud, inside the unfiltered one
    unfiltered, _ = cloud_voxels(cloud, q[:3], None, config, None)
    obstacle = lambda v: (Obstacle("point_cloud", "octree", Pose().se3(), voxels=v),)     # noqa: E731
    assert CollisionChecker(scenario.robot, obstacle(voxels)).first_collision(q) is None
    assert CollisionChecker(scenario.robot, obstacle(unfiltered)).first_collision(q) is not None


def test_range_decimation_and_refusal():
    config = CloudConfig(resolution=0.1, max_range=2.0, padding=0.0, max_points=1000)
    points = np.random.default_rng(1).uniform(-3, 3, size=(5000, 3))
    points[::50] = np.nan
    voxels, report = cloud_voxels(points, np.zeros(3), None, config, None)
    assert report.decimated_to == 1000 and report.finite < 1000
    assert np.all(np.linalg.norm(voxels.centres, axis=1) <= 2.0 + 0.1)
    assert "decimated to 1000" in str(report)
    with pytest.raises(CloudError, match="refused"):
        cloud_voxels(np.zeros((10001, 3)), np.zeros(3), None, config, None)


def test_a_cloud_in_the_live_scene(pipe):
    scenario, _, start = pipe
    scene = LiveScene(scenario)
    cloud = crate_object("octree")
    snapshot = scene.apply([cloud], start.q)
    tree = snapshot.obstacles[-1]
    # the crate straddles y = 0: two 1 m tiles (one OcTree obstacle each), all its voxels between them
    tiles = [o for o in snapshot.obstacles if o.name.startswith("crate")]
    assert [o.name for o in tiles] == ["crate/0", "crate/1"] and all(o.kind == "octree" for o in tiles)
    together = np.concatenate([o.voxels.centres for o in tiles])
    np.testing.assert_array_equal(np.unique(together, axis=0), np.unique(cloud.voxels.centres, axis=0))
    assert all(len(set(np.floor(o.voxels.centres[:, 1]).tolist())) == 1 for o in tiles)
    restored = pickle.loads(pickle.dumps(snapshot))            # as the search process receives it
    np.testing.assert_array_equal(restored.obstacles[-1].voxels.centres, tree.voxels.centres)
    assert restored.obstacles[-1].geometry().getResolution() == pytest.approx(RESOLUTION)
    moved = scene.apply([SceneObject("crate", Operation.MOVE, Pose((0.0, 5.0, 0.0)))], start.q)
    np.testing.assert_allclose(moved.obstacles[-1].placement.translation, [0.0, 5.0, 0.0])
    with pytest.raises(SceneError) as error:
        scene.apply([SceneObject("crate", Operation.APPEND, voxels=cloud.voxels)], start.q)
    assert error.value.code == SceneErrorCode.INVALID_CLOUD
    bad = VoxelCloud(np.array([[0.0, 0.0, np.inf]]), RESOLUTION)
    with pytest.raises(SceneError, match=r"voxels\[0\]"):
        scene.apply([SceneObject("other", voxels=bad)], start.q)
    assert scene.version == 2
