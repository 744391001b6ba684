"""`aerial-cap bench-sim`: wall-clock cost of one 1 ms closed-loop step on the pipe scenario.

One step is Gamma_IK + Gamma_DY + the plant (ABA, integration, state bounds); tracking, manipulability and
collisions are checked every 10 ms. The figure is ClosedLoopSimulator.run as the planner uses it (semi-implicit
Euler: the compiled loop, one call per 10 ms, the coal collision check in Python), everything included.
The motion goes back and forth along the pipe surface between the start and the default `simulate`
manoeuvre's end. Prints one JSON line.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=100.0, help="simulated seconds per repetition")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions (the figure is the median)")
    parser.add_argument("--accuracy", action="store_true",
                        help="also measure the semi-implicit Euler error against RK4 (same 1 kHz controller)")


def _back_and_forth(loop, seconds: float, dt: float):
    import numpy as np

    from aerial_cap_planner.core.control.tasks import TaskReference
    from aerial_cap_planner.core.planning.task_space import hover_then_move
    x0 = loop.search_point(loop.scenario.start_tip)
    x1 = x0 + np.array([0.6, 0.5])
    leg = 3.0
    parts, t_end, forward = [], 0.0, True
    while t_end < seconds:
        a, b = (x0, x1) if forward else (x1, x0)
        part = hover_then_move(loop.task_space, a, b, 0.5, leg, dt)
        rows = slice(0 if not parts else 1, None)
        parts.append(TaskReference(part.t[rows] + t_end, part.y[rows], part.yd[rows], part.ydd[rows]))
        t_end = float(parts[-1].t[-1])
        forward = not forward
    return TaskReference.concatenate(parts)


def run(args) -> int:
    import numpy as np

    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.core.simulation.simulator import SimulationConfig

    scenario = load_scenario("pipe")
    loop = ClosedLoop.build(scenario, config=SimulationConfig(stop_at_violation=False))
    start = loop.start_state()
    reference = _back_and_forth(loop, args.seconds, loop.simulator.config.dt)
    loop.simulator.run(start, _back_and_forth(loop, 1.0, 1e-3))  # warm-up: numba compilation or cache load
    costs, result = [], None
    for _ in range(max(1, args.repeat)):
        began = time.perf_counter()
        result = loop.simulator.run(start, reference)
        costs.append((time.perf_counter() - began) / result.steps * 1e6)
    figures = {
        "scenario": "pipe",
        "simulated_s": float(result.t[-1]),
        "steps": result.steps,
        "us_per_step": statistics.median(costs),
        "us_per_step_best": min(costs),
        "repeat": len(costs),
        "collision_check_period_s": loop.simulator.config.check_every * loop.simulator.config.dt,
        "valid": result.valid,
        "max_tip_error_m": result.max_tip_error,
    }
    if args.accuracy:
        rk4 = ClosedLoop.build(scenario, config=SimulationConfig(stop_at_violation=False, integrator="rk4"))
        short = _back_and_forth(loop, 10.0, 1e-3)
        euler_result = loop.simulator.run(start, short)
        rk4_result = rk4.simulator.run(start, short)
        figures["euler_vs_rk4_max_tip_deviation_m"] = float(np.abs(euler_result.tip - rk4_result.tip).max())
        figures["euler_vs_rk4_max_configuration_deviation"] = float(np.abs(euler_result.q - rk4_result.q).max())
        figures["accuracy_simulated_s"] = float(short.t[-1])
    print(json.dumps(figures))
    return 0
