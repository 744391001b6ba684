"""An inside corner's rounding is solid matter in the MuJoCo world (core/physics/fillet.py).

inside_corner is planned on its two walls joined by a 1.2 m rounding; with the walls alone in MuJoCo the planned
profile was up to 136 mm away from any matter (bench-physics: the normal force zero for 2.1 s of the plan). The
rays cast along the profile's inward normal from 10 mm outside it must meet matter within the fillet's sagitta of
the profile everywhere along the rounding and the walls, and the fillet boxes must be the tip's surface.
"""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from aerial_cap_planner.core.physics.fillet import SAGITTA, fillet_boxes, matches_planes
from aerial_cap_planner.core.physics.mujoco_model import FILLET
from aerial_cap_planner.core.physics.mujoco_plant import MujocoPlant, _tip_on_surface
from aerial_cap_planner.core.scene.scenario import load_scenario

ABOVE = 0.01    # m: where the rays start, outside the profile


@pytest.fixture(scope="module")
def corner():
    return load_scenario("inside_corner")


def _gaps(plant: MujocoPlant, surface, heights=(0.6, 1.2, 2.2)) -> np.ndarray:
    """Distance from the profile to the first matter along -n, at points along the rounding and past its ends."""
    model, data = plant.model, plant.data
    data.qpos[2] = 50.0         # the robot out of the rays' way
    mujoco.mj_forward(model, data)
    s2 = np.linspace(-0.8, 0.8, 641)
    s = np.stack(np.broadcast_arrays(np.asarray(heights)[:, None], s2[None, :]), axis=-1).reshape(-1, 2)
    points, normals = surface.point(s), surface.normal_at(s)
    found = np.zeros(1, np.int32)
    return np.array([mujoco.mj_ray(model, data, p + ABOVE * n, -n, None, 1, -1, found) for p, n in
                     zip(points, normals)]) - ABOVE


def test_the_rounding_is_matter_within_the_sagitta(corner):
    plant = MujocoPlant(corner.robot, corner.obstacles, surface=corner.surface)
    gaps = _gaps(plant, corner.surface)
    # the polygon is proud of the profile by at most its sagitta (measured along the normal: 2.5 um for 2 um)
    assert gaps.max() <= 1e-9 and gaps.min() >= -1.5 * SAGITTA, (gaps.min(), gaps.max())


def test_without_the_surface_the_rounding_is_empty(corner):
    """The plant of the sharp corner (no surface given): the profile's middle is far from any wall."""
    gaps = _gaps(MujocoPlant(corner.robot, corner.obstacles), corner.surface)
    assert gaps.max() > 0.1


def test_fillet_boxes_are_the_tips_surface(corner):
    plant = MujocoPlant(corner.robot, corner.obstacles, surface=corner.surface)
    scene = plant.scene
    boxes = [g for g, label in enumerate(scene.geom_label) if label == FILLET]
    assert len(boxes) == len(fillet_boxes(corner.surface)) > 10
    assert set(boxes) <= scene.inspection_geoms
    assert all(_tip_on_surface(scene, scene.tip_geom, g) for g in boxes)


def test_no_fillet_without_both_walls(corner):
    """A scene (a live one) without one of the corner's planes gets no fillet."""
    kept = tuple(o for o in corner.obstacles if o.name != "south_wall")
    assert not matches_planes(corner.surface, [o for o in kept if o.kind == "plane"])
    plant = MujocoPlant(corner.robot, kept, surface=corner.surface)
    assert FILLET not in plant.scene.geom_label


def test_other_surfaces_add_nothing():
    pipe = load_scenario("pipe")
    plain = MujocoPlant(pipe.robot, pipe.obstacles)
    given = MujocoPlant(pipe.robot, pipe.obstacles, surface=pipe.surface)
    assert given.model.ngeom == plain.model.ngeom


def test_a_move_across_the_corner_keeps_the_contact_on_the_fillet(corner):
    """The tip moved from the west wall across the rounding to the south wall (preload 0.05 mm, friction 0):
    the normal force positive in 93.4 % of the move with the fillet, 72.3 % on the sharp walls (measured)."""
    import dataclasses

    from aerial_cap_planner.core.physics.execution import execute_on_mujoco
    from aerial_cap_planner.core.planning.task_space import hover_then_move
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    from aerial_cap_planner.core.simulation.simulator import SimulationConfig
    loop = ClosedLoop.build(corner, config=SimulationConfig(dt=1e-3, check_every=10, stop_at_violation=False))
    tip = np.array([0.0, 1.0, 1.6])          # on the west wall, below the junction box
    start = loop.rest_state(corner.tip_surface.point(corner.tip_surface.coordinates(tip)))
    x0 = loop.search_point(tip, start.q)
    x1 = np.array([x0[0], 0.9])              # on the south wall, before the downpipe
    reference = hover_then_move(loop.task_space, x0, x1, 1.0, 5.0, 1e-3, 0.5)
    contact = dataclasses.replace(corner.robot.contact, friction=0.0)
    shares = {}
    for name, surface in (("walls", None), ("fillet", corner.surface)):
        plant = MujocoPlant(corner.robot, corner.obstacles, dt=1e-3, contact_properties=contact, surface=surface)
        run = execute_on_mujoco(loop, plant, start, reference, 1e-3, record_every=5, contact_preload=5e-5)
        moving = run.t >= start.t + 0.5
        shares[name] = float((run.normal_force[moving] > 0.0).mean())
        assert not run.collisions
        assert run.tip_error.max() <= 1e-3
    assert shares["walls"] < 0.8 and shares["fillet"] > 0.9, shares
