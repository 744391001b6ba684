"""`aerial-cap simulate`: the closed loop on a scenario: hover, then a manoeuvre along the inspection surface."""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from aerial_cap_planner.commands.options import (
    add_model_error_arguments,
    add_parameter_arguments,
    add_scenario_arguments,
    fail,
    load_scenario_from_args,
    model_error_from_args,
    write_json,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument("--hover", type=float, default=1.0, help="seconds of hover before the manoeuvre")
    parser.add_argument("--duration", type=float, default=3.0, help="seconds of the minimum-jerk manoeuvre")
    parser.add_argument("--settle", type=float, default=1.0, help="seconds of hold after it")
    parser.add_argument("--displacement", type=float, nargs=2, default=None, metavar=("DS1", "DS2"),
                        help="move in surface coordinates (plane: dx dy [m]; cylinder: axial [m], angle [rad]); "
                             "default 0.6 0.5 on a cylinder, 1.0 0.0 on a plane")
    from aerial_cap_planner.core.parameters import declared
    from aerial_cap_planner.core.simulation.simulator import SimulationConfig
    add_parameter_arguments(parser, declared(SimulationConfig, "integrator"))
    from aerial_cap_planner.core.physics.disturbances import DisturbanceConfig
    from aerial_cap_planner.ros.parameters import SimulatorNodeSettings
    # --engine mujoco: the same closed loop on MuJoCo's plant (core/physics/execution.py), with contact, wind and
    # sensing errors (simulator_node's parameters of the same names).
    add_parameter_arguments(parser, declared(SimulatorNodeSettings, "engine", "contact_friction")
                            + declared(DisturbanceConfig))
    parser.add_argument("--contact-preload", type=float, default=0.0, metavar="M",
                        help="--engine mujoco: the controller's tip reference pressed this deep [m] into the surface "
                             "(controller_node's contact_preload; 0: the plan's reference, the paper's)")
    parser.add_argument("--dt", type=float, default=1e-3, help="integration and control step [s]")
    add_model_error_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("out"), help="directory for the plot and JSON")


def run(args) -> int:
    """Build the closed loop, run the manoeuvre, print and write the summary and the tracking figure."""
    if min(args.hover, args.settle) < 0 or args.duration <= 0 or args.dt <= 0:
        fail("--hover and --settle must be >= 0, --duration and --dt > 0")
    loop, start, reference = _manoeuvre(args)
    if args.engine == "mujoco":
        return _run_mujoco(args, loop, start, reference)
    began = time.perf_counter()
    result = loop.simulator.run(start, reference)
    summary = _summary(loop, result, time.perf_counter() - began)
    _print_summary(summary, loop, result)
    _write_outputs(args.out, summary, loop, result)
    return 0 if result.valid else 1


def _manoeuvre(args):
    """(closed loop, start state, reference): hover, then a move of `--displacement` along the surface."""
    import numpy as np

    from aerial_cap_planner.core.planning.task_space import hover_then_move
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop, StartStateError
    from aerial_cap_planner.core.simulation.simulator import SimulationConfig
    scenario = load_scenario_from_args(args)
    plant_error = model_error_from_args(args)        # checks --disturbance too
    config = SimulationConfig(dt=args.dt, check_every=max(1, round(0.01 / args.dt)), stop_at_violation=False,
                              integrator=args.integrator, disturbance=tuple(args.disturbance))
    loop = ClosedLoop.build(scenario, plant_error=plant_error, config=config)
    try:
        start = loop.start_state()
    except StartStateError as exc:
        fail(str(exc))
    displacement = args.displacement
    if displacement is None:
        displacement = (0.6, 0.5) if scenario.surface.kind == "cylinder" else (1.0, 0.0)
    x0 = loop.search_point(scenario.start_tip)
    x1 = x0 + np.asarray(displacement, dtype=float)
    return loop, start, hover_then_move(loop.task_space, x0, x1, args.hover, args.duration, args.dt, args.settle)


def _summary(loop, result, elapsed: float) -> dict:
    import numpy as np
    error = result.tip_error
    robot = loop.plant_model
    rotors = robot.n_rotors
    return {
        "scenario": loop.scenario.name,
        "simulated_s": float(result.t[-1] - result.t[0]),
        "wall_clock_s": elapsed,
        "us_per_step": elapsed / max(result.steps, 1) * 1e6,
        "max_tip_error_m": float(error.max()),
        "rms_tip_error_m": float(np.sqrt(np.mean(error ** 2))),
        "final_tip_error_m": float(error[-1]),
        "thrust_min_N": float(result.u_required[:, :rotors].min()),
        "thrust_max_N": float(result.u_required[:, :rotors].max()),
        "thrust_bounds_N": [robot.actuation.f_min, robot.actuation.f_max],
        "model_error": vars(robot.model_error),
        "valid": result.valid,
        "violation": result.violation.as_dict() if result.violation else None,
    }


def _print_summary(summary: dict, loop, result) -> None:
    actuation = loop.plant_model.actuation
    print(f"scenario {summary['scenario']}: {summary['simulated_s']:.1f} s simulated in "
          f"{summary['wall_clock_s']:.2f} s ({summary['us_per_step']:.1f} us/step)")
    print(f"tip error: max {summary['max_tip_error_m'] * 1000:.3f} mm, rms {summary['rms_tip_error_m'] * 1000:.3f} mm, "
          f"final {summary['final_tip_error_m'] * 1000:.4f} mm")
    print(f"rotor thrusts required: {summary['thrust_min_N']:.2f} .. {summary['thrust_max_N']:.2f} N "
          f"(bounds {actuation.f_min:.1f} .. {actuation.f_max:.1f} N)")
    print("validity: " + ("valid" if result.valid else f"INVALID, {result.violation}"))


def _write_outputs(out, summary: dict, loop, result) -> None:
    from aerial_cap_planner.plots import tracking_figure
    name, robot = summary["scenario"], loop.plant_model
    figure = tracking_figure(out / f"simulate_{name}.png", result.t, result.tip, result.tip_desired, result.q,
                             result.u, (robot.actuation.f_min, robot.actuation.f_max), robot.arm_joint_names,
                             f"{name}: hover, then a surface manoeuvre")
    write_json(out / f"simulate_{name}.json", summary)
    print(f"wrote {figure} and {out / f'simulate_{name}.json'}")


def _run_mujoco(args, loop, start, reference) -> int:
    """The manoeuvre on MuJoCo's plant: tip tracking, contact force on the tip, collisions, step cost."""
    import dataclasses

    import numpy as np

    from aerial_cap_planner.commands.options import parameter_values
    from aerial_cap_planner.core.physics.disturbances import DisturbanceConfig
    from aerial_cap_planner.core.physics.execution import execute_on_mujoco
    from aerial_cap_planner.core.physics.mujoco_plant import MujocoPlant
    from aerial_cap_planner.plots import tracking_figure
    if args.integrator != "euler":
        fail("--engine mujoco steps with MuJoCo's semi-implicit Euler: --integrator euler only")
    disturbances = DisturbanceConfig(**parameter_values(args, _disturbance_options()))
    scenario, robot = loop.scenario, loop.scenario.robot
    contact = robot.contact
    if args.contact_friction >= 0:
        contact = dataclasses.replace(contact, friction=args.contact_friction)
    plant = MujocoPlant(robot, scenario.obstacles, tuple(args.disturbance), dt=args.dt,
                        model_error=model_error_from_args(args), contact_properties=contact,
                        surface=scenario.surface)
    if args.contact_preload < 0:
        fail("--contact-preload must be >= 0")
    run = execute_on_mujoco(loop, plant, start, reference, args.dt, disturbances, loop.simulator.config.check_every,
                            args.contact_preload)
    error = run.tip_error
    touching = run.in_contact
    summary = {
        "scenario": scenario.name, "engine": "mujoco", "simulated_s": float(run.t[-1] - run.t[0]),
        "wall_clock_s": run.wall_time, "us_per_step": run.us_per_step,
        "max_tip_error_m": float(error.max()), "rms_tip_error_m": float(np.sqrt(np.mean(error ** 2))),
        "final_tip_error_m": float(error[-1]), "friction": contact.friction, "contact_preload_m": args.contact_preload,
        "tip_in_contact_share": float(touching.mean()),
        "positive_normal_force_share": float((run.normal_force > 0).mean()),
        "max_normal_force_N": float(run.normal_force.max()),
        "max_tangential_force_N": float(run.tangential_force.max()),
        "collisions": [f"{c} at t={t:.3f} s" for t, c in run.collisions], "collision_steps": run.collision_steps,
        "disturbances": dataclasses.asdict(disturbances),
        "valid": not run.collisions and float(error.max()) <= robot.limits.tracking_error,
    }
    print(f"scenario {scenario.name} on MuJoCo: {summary['simulated_s']:.1f} s simulated in {run.wall_time:.2f} s "
          f"({run.us_per_step:.1f} us/step with the controller)")
    print(f"tip error: max {summary['max_tip_error_m'] * 1000:.3f} mm, rms {summary['rms_tip_error_m'] * 1000:.3f} mm")
    print(f"tip on the surface {100 * summary['tip_in_contact_share']:.1f} % of the samples, normal force > 0 in "
          f"{100 * summary['positive_normal_force_share']:.1f} %, peak normal {summary['max_normal_force_N']:.3f} N, "
          f"peak tangential {summary['max_tangential_force_N']:.3f} N (friction {contact.friction:g})")
    print(f"collisions: {len(run.collisions)}" + (f" (first: {summary['collisions'][0]})" if run.collisions else ""))
    out = args.out
    figure = tracking_figure(out / f"simulate_{scenario.name}_mujoco.png", run.t, run.tip, run.tip_desired, run.q,
                             run.u, (robot.actuation.f_min, robot.actuation.f_max), robot.arm_joint_names,
                             f"{scenario.name} on MuJoCo: hover, then a surface manoeuvre")
    write_json(out / f"simulate_{scenario.name}_mujoco.json", summary)
    print(f"wrote {figure} and {out / f'simulate_{scenario.name}_mujoco.json'}")
    return 0 if summary["valid"] else 1


def _disturbance_options():
    from aerial_cap_planner.core.parameters import declared
    from aerial_cap_planner.core.physics.disturbances import DisturbanceConfig
    return declared(DisturbanceConfig)
