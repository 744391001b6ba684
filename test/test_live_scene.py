"""The live scene (core/scene/live_scene.py): versioned atomic changes, their validation, the collision model."""
import math

import numpy as np
import pytest

from aerial_cap_planner.core.scene.collision import CollisionChecker
from aerial_cap_planner.core.scene.live_scene import (
    LiveScene,
    Mesh,
    Operation,
    Plane,
    Pose,
    Primitive,
    SceneError,
    SceneErrorCode,
    SceneObject,
)
from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop


@pytest.fixture(scope="module")
def pipe():
    scenario = load_scenario("pipe")
    return scenario, ClosedLoop.build(scenario).start_state().q


def box(oid, position, size=(0.2, 0.2, 0.2), op=Operation.ADD, **kw):
    return SceneObject(oid, op, Pose(tuple(position)), primitives=(Primitive("box", tuple(size)),), **kw)


def test_seeded_scene_is_the_scenarios(pipe):
    scenario, _ = pipe
    scene = LiveScene(scenario)
    assert scene.version == 0
    assert scene.snapshot.obstacles == scenario.obstacles
    assert scene.scenario_now().obstacles == scenario.obstacles


def test_add_move_append_remove_round_trip(pipe):
    scenario, q = pipe
    scene = LiveScene(scenario)
    far = np.array([5.0, 5.0, 1.0])
    s1 = scene.apply([box("crate", far)], q)
    assert s1.version == 1 and s1.obstacles[-1].name == "crate"
    np.testing.assert_allclose(s1.obstacles[-1].placement.translation, far)
    turned = (0.0, 0.0, math.sin(0.5), math.cos(0.5))
    s2 = scene.apply([SceneObject("crate", Operation.MOVE, Pose((6.0, 5.0, 1.0), turned))], q)
    moved = s2.obstacles[-1]
    np.testing.assert_allclose(moved.placement.translation, [6.0, 5.0, 1.0])
    np.testing.assert_allclose(moved.placement.rotation[:2, 0], [math.cos(1.0), math.sin(1.0)], atol=1e-12)
    sphere = Primitive("sphere", (0.1,), Pose((0.0, 0.0, 0.5)))
    s3 = scene.apply([SceneObject("crate", Operation.APPEND, primitives=(sphere,))], q)
    names = [o.name for o in s3.obstacles]
    assert names[-2:] == ["crate/0", "crate/1"]
    np.testing.assert_allclose(s3.obstacles[-1].placement.translation, [6.0, 5.0, 1.5])     # in the object's frame
    s4 = scene.apply([SceneObject("crate", Operation.REMOVE)], q)
    assert s4.version == 4 and s4.obstacles == scenario.obstacles


def test_one_version_per_apply_and_replacing_add(pipe):
    scenario, q = pipe
    scene = LiveScene(scenario)
    snapshot = scene.apply([box(f"b{i}", (5.0 + i, 5.0, 1.0)) for i in range(5)] + [box("b0", (3.0, 5.0, 1.0))], q)
    assert snapshot.version == 1
    assert len(snapshot.obstacles) == len(scenario.obstacles) + 5
    np.testing.assert_allclose(snapshot.entry("b0").obstacles[0].placement.translation, [3.0, 5.0, 1.0])


def test_meshes_and_planes(pipe):
    scenario, q = pipe
    scene = LiveScene(scenario)
    tetra = Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float),
                 np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]))
    # the plane z >= 6 (solid above: -z + 6 <= 0), in an object frame raised by 1 m: solid above z = 7
    snapshot = scene.apply([SceneObject("tetra", pose=Pose((5.0, 5.0, 0.5)), meshes=(tetra,)),
                            SceneObject("ceiling", pose=Pose((0.0, 0.0, 1.0)), planes=(Plane((0.0, 0.0, -1.0, 6.0)),))],
                           q)
    ceiling = snapshot.entry("ceiling").obstacles[0]
    np.testing.assert_allclose(ceiling.normal, [0, 0, -1])
    assert ceiling.offset == pytest.approx(-7.0)
    assert snapshot.entry("tetra").obstacles[0].kind == "mesh"


def test_the_checker_sees_an_added_obstacle(pipe):
    scenario, q = pipe
    scene = LiveScene(scenario)
    base = q[:3]
    scene.apply([box("near", base + [0.0, 0.0, 0.6], (0.3, 0.3, 0.1))], q)
    checker = CollisionChecker(scenario.robot, scene.scenario_now().obstacles, clearance=0.0)
    moved = q.copy()
    moved[2] += 0.6
    assert checker.first_collision(q) is None
    assert checker.first_collision(moved) is not None and "near" in checker.first_collision(moved)


BAD = [
    ("nan pose", [box("x", (math.nan, 5.0, 1.0))], SceneErrorCode.INVALID_POSE, "pose.position[0]"),
    ("inf orientation", [SceneObject("x", pose=Pose((5, 5, 1), (0, 0, math.inf, 1)),
                                     primitives=(Primitive("sphere", (0.1,)),))],
     SceneErrorCode.INVALID_POSE, "pose.orientation[2]"),
    ("zero quaternion", [SceneObject("x", pose=Pose((5, 5, 1), (0, 0, 0, 0)),
                                     primitives=(Primitive("sphere", (0.1,)),))],
     SceneErrorCode.INVALID_POSE, "pose.orientation"),
    ("remove unknown", [SceneObject("ghost", Operation.REMOVE)], SceneErrorCode.UNKNOWN_OBJECT, "'ghost'"),
    ("move unknown", [SceneObject("ghost", Operation.MOVE)], SceneErrorCode.UNKNOWN_OBJECT, "MOVE"),
    ("empty mesh", [SceneObject("m", meshes=(Mesh(np.zeros((0, 3)), np.zeros((0, 3), int)),))],
     SceneErrorCode.INVALID_MESH, "empty mesh"),
    ("degenerate mesh", [SceneObject("m", meshes=(Mesh(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float),
                                                       np.array([[0, 1, 2]])),))],
     SceneErrorCode.INVALID_MESH, "degenerate"),
    ("mesh index", [SceneObject("m", meshes=(Mesh(np.eye(3), np.array([[0, 1, 3]])),))],
     SceneErrorCode.INVALID_MESH, "meshes[0].triangles[0]"),
    ("zero size", [box("x", (5, 5, 1), (0.2, 0.0, 0.2))], SceneErrorCode.INVALID_SHAPE, "dimensions[1]"),
    ("negative radius", [SceneObject("x", primitives=(Primitive("cylinder", (-0.1, 1.0)),))],
     SceneErrorCode.INVALID_SHAPE, "radius must be > 0"),
    ("dimension count", [SceneObject("x", primitives=(Primitive("box", (0.1, 0.1)),))],
     SceneErrorCode.INVALID_SHAPE, "expected 3 values"),
    ("zero plane", [SceneObject("p", planes=(Plane((0, 0, 0, 1)),))], SceneErrorCode.INVALID_SHAPE, "planes[0].coef"),
    ("unknown frame", [box("x", (5, 5, 1), frame_id="map")], SceneErrorCode.UNKNOWN_FRAME, "'map'"),
    ("no shapes", [SceneObject("x")], SceneErrorCode.INVALID_OBJECT, "at least one shape"),
    ("empty id", [box("", (5, 5, 1))], SceneErrorCode.INVALID_OBJECT, "objects[1]"),
    ("inspection removed", [SceneObject("pipe", Operation.REMOVE)], SceneErrorCode.INVALID_INSPECTION, "exactly 1"),
]


@pytest.mark.parametrize("label, objects, code, text", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_refused_and_the_scene_unchanged(pipe, label, objects, code, text):
    scenario, q = pipe
    scene = LiveScene(scenario)
    before = scene.snapshot
    # a valid change first in the same list: all or none
    with pytest.raises(SceneError) as info:
        scene.apply([box("fine", (5.0, 5.0, 1.0))] + objects, q)
    assert info.value.code == code, str(info.value)
    assert text in str(info.value)
    assert scene.snapshot is before and scene.version == 0


def test_an_object_around_the_robot_is_refused(pipe):
    scenario, q = pipe
    scene = LiveScene(scenario)
    with pytest.raises(SceneError) as info:
        scene.apply([box("fine", (5.0, 5.0, 1.0)), box("trap", q[:3], (0.3, 0.3, 0.3))], q)
    assert info.value.code == SceneErrorCode.ROBOT_IN_COLLISION
    assert "'trap'" in str(info.value) and "inside" in str(info.value)
    assert scene.version == 0
    # without the robot's state the same object is accepted (no robot check)
    assert scene.apply([box("trap", q[:3], (0.3, 0.3, 0.3))]).version == 1


def test_error_codes_match_the_interface():
    from aerial_cap_interfaces.msg import ErrorCode
    for code in SceneErrorCode:
        assert getattr(ErrorCode, code.name) == code.value
