"""The MuJoCo plant (core/physics) against the native plant (Pinocchio), and its contacts.

Tolerance of the dynamics cross-check: both engines compute the exact rigid-body dynamics of the same URDF
inertias (Pinocchio's ABA; MuJoCo's composite-rigid-body mass matrix and its factorization), so they differ
by rounding only: 1e-14 relative was measured on these 100 random states. The bound 1e-9 (relative to
max(1, |v_dot|)) leaves five orders of magnitude for another BLAS or summation order, and is far below what
any modelling mistake gives: a 1 % inertia error, a swapped quaternion convention, a world-frame velocity
taken as body-frame or a drag torque of the wrong sign change v_dot by 1e-3 .. 1 relative.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from aerial_cap_planner.core.model.robot import ContactProperties, ModelError, RobotModel
from aerial_cap_planner.core.physics.mujoco_plant import MujocoPlant
from aerial_cap_planner.core.scene.collision import Obstacle
from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.core.simulation.plant import Plant

RELATIVE = 1e-9


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_yaml()


def random_states(robot: RobotModel, count: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = robot.configuration(rng.uniform(-2.0, 2.0, 3), rng.uniform(-np.pi, np.pi, 3),
                                rng.uniform(robot.arm.lower, robot.arm.upper))
        yield q, rng.normal(0.0, 1.5, robot.nv), rng.uniform(robot.u_min, robot.u_max)


@pytest.mark.parametrize("error, wrench", [
    (ModelError(), (0.0,) * 6),
    (ModelError(), (1.0, -2.0, 0.5, 0.1, 0.2, -0.3)),
    (ModelError(mass_scale=1.1, inertia_scale=0.8, com_offset=(0.01, -0.02, 0.005)), (0.0,) * 6),
])
def test_accelerations_agree_with_pinocchio(robot, error, wrench):
    """Contact and joint limits off: MuJoCo's v_dot (converted to Pinocchio's body-frame convention) is the ABA's,
    with the model error applied to either engine's own model and a world wrench on the vehicle."""
    mujoco_plant = MujocoPlant(robot, (), disturbance=wrench, contact=False, joint_limits=False, model_error=error)
    native = Plant(robot.with_model_error(error) if not error.is_exact() else robot, wrench)
    worst = 0.0
    for q, v, u in random_states(robot, 100, seed=3):
        a_mujoco, u_mujoco = mujoco_plant.acceleration(q, v, u)
        a_native, u_native = native.acceleration(q, v, u)
        np.testing.assert_array_equal(u_mujoco, u_native)
        worst = max(worst, np.abs(a_mujoco - a_native).max() / max(1.0, np.abs(a_native).max()))
    assert worst < RELATIVE


def test_saturation_is_the_native_plants(robot):
    plant = MujocoPlant(robot, (), contact=False)
    q = robot.configuration([0.0, 0.0, 1.0])
    u = np.concatenate([np.full(robot.n_rotors, 20.0), [-9.0, 9.0]])
    _, u_applied = plant.acceleration(q, np.zeros(robot.nv), u)
    np.testing.assert_array_equal(u_applied, np.clip(u, robot.u_min, robot.u_max))


def test_state_round_trip_and_one_step(robot):
    """MuJoCo's free joint (quaternion w first, world linear velocity) converted back and forth; one step moves the
    state as the native semi-implicit Euler step does, to second order in dt (both are v+ = v + a dt, q+ from v+;
    MuJoCo integrates the world velocity and position, Pinocchio the body velocity and on SE(3). Expanding both:
    the body velocities differ by dt^2 (omega_dot x v + omega x v_dot + omega x (omega x v) / 2) + O(dt^3), the
    positions by dt^2 (omega x v) / 2; the bounds below are these with 1.5 x margin."""
    plant = MujocoPlant(robot, (), contact=False, joint_limits=False)
    native = Plant(robot)
    for q, v, u in random_states(robot, 20, seed=5):
        plant.set_state(q, v)
        q_back, v_back = plant.get_state()
        np.testing.assert_allclose(q_back, q, atol=1e-14)
        np.testing.assert_allclose(v_back, v, atol=1e-14)
        dt = 1e-3
        q1, v1, a1, _ = plant.step(q, v, u, dt)
        q2, v2, a2, _ = native.step(q, v, u, dt)
        np.testing.assert_allclose(a1, a2, atol=RELATIVE * max(1.0, np.abs(a2).max()))
        omega, speed = np.linalg.norm(v[3:6]), np.linalg.norm(v[:3])
        v_bound = 1.5 * dt ** 2 * (np.linalg.norm(a2[3:6]) * speed + omega * np.linalg.norm(a2[:3])
                                   + 0.5 * omega ** 2 * speed)
        assert np.abs(v1 - v2).max() < v_bound + 1e-12
        assert np.abs(q1 - q2).max() < 1.5 * dt ** 2 * 0.5 * omega * speed + 1e-12
        assert np.abs(q1 - q).max() > 1e-4       # the step did move


def test_hover_stays_put_in_both(robot):
    q = robot.configuration([0.3, -0.2, 2.0], [0.05, -0.1, 0.7])
    u = robot.hover_inputs(robot.create_data(), q)
    for plant in (MujocoPlant(robot, (), contact=True), Plant(robot)):
        x, v = q.copy(), np.zeros(robot.nv)
        for _ in range(2000):
            x, v, _, _ = plant.step(x, v, u, 1e-3)
        assert np.abs(x - q).max() < 1e-9, type(plant).__name__
        assert np.abs(v).max() < 1e-9, type(plant).__name__


def _tip_on_floor(robot):
    """The nominal posture with the tip sphere resting on the plane z = 0."""
    data = robot.create_data()
    q = robot.configuration([0.0, 0.0, 0.0])
    radius = next(s.dims[0] for s in robot.collision_shapes if s.tool_tip)
    q[2] = radius - robot.end_effector(data, q).position[2]
    return q


def test_tip_pushed_into_the_surface(robot):
    """Inputs that balance gravity and push the tip down with 5 N (G u = g - J^T f with f = +5 N z the floor's
    reaction): after 0.1 s (the soft contact's time constant is 5 ms) the floor pushes the tip up with 5 N.
    The 3 % margin covers the slow drift of this open-loop equilibrium (friction 0.5 holds it; measured 0.2 %)."""
    robot = RobotModel.from_yaml()
    robot.contact = ContactProperties(friction=0.5)
    floor = Obstacle("floor", "plane", pin.SE3.Identity(), normal=np.array([0.0, 0.0, 1.0]), offset=0.0,
                     inspection=True)
    plant = MujocoPlant(robot, (floor,))
    data = robot.create_data()
    q = _tip_on_floor(robot)
    push = np.array([0.0, 0.0, 5.0])
    tau = pin.rnea(robot.model, data, q, np.zeros(robot.nv), np.zeros(robot.nv)) \
        - robot.tip_jacobian(data, q)[:3].T @ push
    u = np.linalg.solve(robot.G, tau)
    x, v = q.copy(), np.zeros(robot.nv)
    for _ in range(100):
        x, v, _, _ = plant.step(x, v, u, 1e-3)
    contact = plant.tip_contact()
    assert contact.touching
    assert contact.normal_force == pytest.approx(5.0, rel=0.03)
    np.testing.assert_allclose(contact.force, push, atol=0.15)
    assert 0.0 < contact.penetration < 2e-3
    assert plant.collisions() == []
    # Without the push the same configuration at hover inputs rests on the floor without force.
    hover = robot.hover_inputs(data, q)
    plant.step(q, np.zeros(robot.nv), hover, 1e-3)
    assert plant.tip_contact().normal_force < 1e-6


def test_collision_is_reported_naming_the_shapes():
    """The vehicle moved into pipe's wall: MuJoCo's contact names the body and the wall, as the planner's checker
    does; the tip resting on the pipe is not a collision."""
    scenario = load_scenario("pipe")
    robot = scenario.robot
    plant = MujocoPlant(robot, scenario.obstacles)
    from aerial_cap_planner.core.scene.collision import CollisionChecker
    checker = CollisionChecker(robot, scenario.obstacles)
    q = robot.configuration([0.0, -1.35, 1.5], [0.0, 0.0, np.pi / 2])
    u = robot.hover_inputs(robot.create_data(), q)
    plant.step(q, np.zeros(robot.nv), u, 1e-3)
    pairs = {c.pair for c in plant.collisions()}
    assert ("body", "wall") in pairs
    assert checker.first_collision(q) in pairs
    assert all(c.depth > 0 for c in plant.collisions())
    assert "body touches wall" in str(next(c for c in plant.collisions() if c.pair == ("body", "wall")))


def test_mesh_obstacle_is_where_coal_has_it():
    """pipe_mesh_valve's STL valve: MuJoCo's mesh geom covers the vertices coal's mesh has in the world."""
    scenario = load_scenario("pipe_mesh_valve")
    robot = scenario.robot
    valve = next(o for o in scenario.obstacles if o.kind == "mesh")
    plant = MujocoPlant(robot, scenario.obstacles)
    geom = plant.model.geom(f"scene:{valve.name}")
    world_vertices = valve.mesh.vertices @ valve.placement.rotation.T + valve.placement.translation
    # MuJoCo re-centres a mesh on its own frame and moves the geom by the inverse: the extent is unchanged.
    mesh = plant.model.mesh(int(plant.model.geom_dataid[geom.id]))
    start, count = int(mesh.vertadr[0]), int(mesh.vertnum[0])
    local = plant.model.mesh_vert[start:start + count]
    plant.acceleration(robot.configuration([0.0, 0.0, 3.0]), np.zeros(robot.nv), np.zeros(robot.nu))
    rotation = plant.data.geom_xmat[geom.id].reshape(3, 3)
    placed = local @ rotation.T + plant.data.geom_xpos[geom.id]
    np.testing.assert_allclose(placed.min(axis=0), world_vertices.min(axis=0), atol=1e-9)
    np.testing.assert_allclose(placed.max(axis=0), world_vertices.max(axis=0), atol=1e-9)


def test_a_changed_scene_is_compiled_into_the_plant():
    """A box put around the vehicle (a live scene's change): no contact before, the body touching it after
    use_obstacles; the same state and inputs step alike otherwise (the robot and its options unchanged); a
    point-cloud OcTree is left out and named."""
    scenario = load_scenario("pipe")
    robot = scenario.robot
    plant = MujocoPlant(robot, scenario.obstacles)
    q = robot.configuration([-1.0, 0.0, 2.8], [0.0, 0.0, 0.0])       # above the pipe, clear of it
    u = robot.hover_inputs(robot.create_data(), q)
    free = plant.step(q, np.zeros(robot.nv), u, 1e-3)
    assert not plant.collisions()
    box = Obstacle("crate", "box", pin.SE3(np.eye(3), q[:3].copy()), size=(0.2, 0.2, 0.2))
    plant.use_obstacles(tuple(scenario.obstacles) + (box,))
    plant.step(q, np.zeros(robot.nv), u, 1e-3)
    assert any(c.pair[1] == "crate" for c in plant.collisions()) and plant.skipped == ()
    plant.use_obstacles(tuple(scenario.obstacles))
    again = plant.step(q, np.zeros(robot.nv), u, 1e-3)
    assert not plant.collisions()
    assert all(np.allclose(a, b, rtol=0.0, atol=1e-12) for a, b in zip(free, again))
    from aerial_cap_planner.core.scene.point_cloud import VoxelCloud
    cloud = VoxelCloud(np.array([[0.0, 0.0, 0.5]]), 0.02)
    voxels = Obstacle("point_cloud", "octree", pin.SE3.Identity(), voxels=cloud)
    plant.use_obstacles(tuple(scenario.obstacles) + (voxels,))
    assert plant.skipped == ("point_cloud",)
