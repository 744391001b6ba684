"""Collision checking with coal: free, colliding and tip-contact poses in both scenarios."""
import numpy as np
import pytest

from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop


@pytest.fixture(scope="module")
def checkers(scenarios):
    return {name: ClosedLoop.build(s).checker for name, s in scenarios.items()}


@pytest.mark.parametrize("name", ["pipe", "cluttered"])
def test_start_pose_is_tip_contact_and_free(name, checkers, start_states, scenarios):
    checker, q = checkers[name], start_states[name].q
    tip = scenarios[name].robot.end_effector(scenarios[name].robot.create_data(), q).position
    # the tip sphere touches the inspection surface ...
    assert abs(scenarios[name].surface.signed_distance(tip) - scenarios[name].tip_radius) < 1e-5
    # ... which is allowed: no collision
    assert checker.first_collision(q) is None
    clearance, _ = checker.clearance(q)
    assert clearance > 0.0


@pytest.mark.parametrize("name", ["pipe", "cluttered"])
def test_tip_pushed_into_the_surface_brings_the_link_into_collision(name, checkers, start_states, scenarios):
    """Sinking the whole robot towards the surface: first only the tip penetrates (still the allowed
    contact), deeper the shortened link-2 capsule touches the surface, which is a collision."""
    q = start_states[name].q.copy()
    normal = -scenarios[name].robot.end_effector(scenarios[name].robot.create_data(), q).rotation[:, 0]
    shallow = q.copy()
    shallow[:3] -= 0.01 * normal
    assert checkers[name].first_collision(shallow) is None
    deep = q.copy()
    deep[:3] -= 0.06 * normal
    assert checkers[name].first_collision(deep) == ("link2", scenarios[name].inspection.name)


def test_vehicle_inside_an_obstacle_collides(checkers, scenarios, robot):
    q = robot.configuration([0.9, 0.0, 0.6])        # the vehicle in the U's closed end
    pair = checkers["cluttered"].first_collision(q)
    assert pair is not None and pair[1] == "u_bottom"
    q = robot.configuration([0.0, 0.0, 1.8])        # over the pipe, body inside the valve actuator
    assert checkers["pipe"].first_collision(q) is not None


def test_shallow_penetration_is_detected(checkers, robot):
    """With coal's default request a pose 20 mm in penetration was reported free (docs/toolchain.md)."""
    wall_face = 0.9 - 0.05                            # west face of u_bottom
    body_radius = 0.36
    q = robot.configuration([wall_face - body_radius + 0.02, 0.0, 0.6], joints=[1.4, 0.2])
    assert checkers["cluttered"].first_collision(q) is not None
    q = robot.configuration([wall_face - body_radius - 0.02, 0.0, 0.6], joints=[1.4, 0.2])
    assert checkers["cluttered"].first_collision(q) is None


def test_tip_against_an_ordinary_obstacle_is_a_collision(checkers, robot, scenarios):
    """Only the inspection surface may touch the tip: the tip sphere 5 mm into the top of a crate collides,
    1 mm above it does not."""
    data = robot.create_data()
    q = robot.configuration([0.0, 0.0, 0.0])
    tip = robot.end_effector(data, q).position
    crate_top = 0.9
    for gap, expected in ((-0.005, ("tip", "crate_1")), (0.001, None)):
        pose = q.copy()
        pose[:3] += np.array([-1.6, 1.6, crate_top + 0.015 + gap]) - tip
        assert checkers["cluttered"].first_collision(pose) == expected


def test_self_collision_of_the_arm_with_the_body(checkers, robot):
    q = robot.configuration([0.0, 0.0, 1.5], joints=[0.4, -2.35])   # link 2 folded up into the rotors
    pair = checkers["cluttered"].first_collision(q)
    assert pair is not None and "body" in pair


def test_clearance_to_a_lone_obstacle_beyond_the_local_radius(robot):
    """With the broad phase on and nothing near the robot, clearance_at still finds the nearest obstacle (exactly
    the all-pairs distance), however far it is."""
    import pinocchio as pin

    from aerial_cap_planner.core.scene.collision import CollisionChecker, Obstacle
    q = robot.configuration([0.0, 0.0, 1.0])
    for offset in (1.0, 6.0, 40.0):
        box = Obstacle("far_box", "box", pin.SE3(np.eye(3), np.array([offset, 0.0, 1.0])), (0.2, 0.2, 0.2))
        checker = CollisionChecker(robot, (box,), clearance=0.05)
        distance, pair = checker.clearance_at(q)
        assert pair[1] == "far_box" and 0.0 < distance < offset
        assert distance == pytest.approx(CollisionChecker(robot, (box,), clearance=0.05,
                                                          broad_phase=False).clearance_at(q)[0], abs=1e-9)


def test_with_inspection_lets_the_tip_rest_on_another_surface_of_the_scene():
    """inspection_plant flags its default surface (low_pipe) only: the robot resting with the tip on the tank is a
    clearance violation there, and valid once the tank is an inspection surface too (a mission's start)."""
    from aerial_cap_planner.core.scene.scenario import load_scenario
    scenario = load_scenario("inspection_plant")
    on_tank = ClosedLoop.build(scenario.on_surface("tank"))
    state = on_tank.rest_state(on_tank.scenario.tip_surface.point(np.array([0.2, 0.0])))
    assert on_tank.state_problem(state.q) is None
    default = ClosedLoop.build(scenario).checker
    contact = default.check(state.q)
    assert contact is not None and "tank" in str(contact)
    assert default.with_inspection(scenario.surface_names).check(state.q) is None
    # only the named ones: the tip on the tank is still refused when the tank is not named
    assert default.with_inspection(["floor"]).check(state.q) is not None
