"""Compiling the numba kernels ahead of use (they are cached on disk next to their modules, `cache=True`).

A cold cache costs tens of seconds of compilation in the first process that runs a kernel; `make install`
(and `aerial-cap warm-up` after a colcon install, whose copy of the package has a cache of its own) runs
`warm_up_kernels` once so that nodes start streaming in seconds and no planning budget pays for compilation.
Kernels are specialised by argument types, not by scenario: one scenario compiles them all.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WarmUpReport:
    """How long the warm-up took, in all and per kernel group."""

    seconds: float                       # wall time of the whole warm-up
    steps: tuple[tuple[str, float], ...]  # (what, seconds) in order


def warm_up_kernels(scenario) -> WarmUpReport:
    """Run every compiled kernel once: the planner's closed loop and quasi-metric (the search), the plant's
    integrators (simulator_node) and the controller's step (controller_node, the simulator's fail-safe)."""
    from aerial_cap_planner.core.planning.planner import ControlAwarePlanner
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    from aerial_cap_planner.core.simulation.plant import INTEGRATORS, Plant

    began = time.perf_counter()
    steps = []

    def timed(what, job):
        t0 = time.perf_counter()
        job()
        steps.append((what, time.perf_counter() - t0))

    loop = ClosedLoop.build(scenario)
    start = loop.start_state()
    dt = loop.simulator.config.dt
    timed("planner search (closed loop, quasi-metric)", lambda: ControlAwarePlanner(loop).warm_up(start))
    robot = loop.plant_model
    hover = robot.hover_inputs(robot.create_data(), start.q)
    for integrator in INTEGRATORS:
        plant = Plant(robot, (0.0,) * 6, integrator)
        timed(f"plant step ({integrator})", lambda p=plant: p.step(start.q, start.v, hover, dt))

    def controller_step():
        ctrl = loop.controller
        ctrl.reset(start.q, start.v)
        y = ctrl.measure_task(robot.create_data(), start.q)
        ctrl.step(start.q, start.v, np.concatenate([y, np.zeros_like(y), np.zeros_like(y)]), dt)
    timed("controller step", controller_step)
    return WarmUpReport(time.perf_counter() - began, tuple(steps))
