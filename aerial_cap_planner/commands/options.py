"""Options and helpers shared by the subcommands."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_scenario_arguments(parser: argparse.ArgumentParser, default: str | None = "pipe",
                           suites: bool = False) -> None:
    group = parser.add_mutually_exclusive_group(required=default is None)
    default_note = f"; default {default}" if default else ""
    group.add_argument("--scenario", default=None, metavar="NAME",
                       help=f"a shipped scenario (config/scenarios/NAME.yaml){default_note}")
    group.add_argument("--scenario-file", type=Path, metavar="PATH", help="any scenario YAML file")
    if suites:
        group.add_argument("--suite", default=None, metavar="NAME",
                           help="every scenario of a suite (config/suites/NAME.yaml: hard, shipped)")
        group.add_argument("--halls", type=int, nargs="+", default=None, metavar="N",
                           help="the scaling benchmark: floor-inspection halls of about N columns (one per 2.5 m^2, "
                                "core/scene/halls.py), one hall per seed")
    parser.set_defaults(default_scenario=default, suite=None, halls=None)


def suite_scenarios(name: str) -> list[str]:
    """The scenario names of a shipped suite; exits with status 2 naming the known suites otherwise."""
    from aerial_cap_planner.core.config import ConfigError, Section, load_yaml, package_config_dir
    folder = package_config_dir() / "suites"
    path = folder / f"{name}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in folder.glob("*.yaml")))
        fail(f"unknown suite {name!r}; shipped: {known}")
    from aerial_cap_planner.core.scene.scenario import scenario_path
    try:
        root = Section(load_yaml(path), "")
        root.string("description", "")
        scenarios = root.raw("scenarios")
        if not isinstance(scenarios, list) or not scenarios or not all(isinstance(x, str) for x in scenarios):
            raise ConfigError("scenarios", f"expected a non-empty list of scenario names, got {scenarios!r}")
        root.close()
        for scenario in scenarios:
            scenario_path(scenario)
    except ConfigError as exc:
        fail(f"invalid suite {path}: {exc}")
    return scenarios


def load_scenario_from_args(args):
    """The scenario the options name; exits with status 2 and the offending key on a malformed file."""
    from aerial_cap_planner.core.config import ConfigError
    from aerial_cap_planner.core.scene.scenario import load_scenario
    try:
        if args.scenario_file is not None:
            return load_scenario(path=args.scenario_file)
        return load_scenario(args.scenario or args.default_scenario)
    except ConfigError as exc:
        fail(f"invalid scenario: {exc}")


def _model_error_parameters():
    from aerial_cap_planner.core.model.robot import ModelError
    from aerial_cap_planner.core.parameters import declared
    from aerial_cap_planner.core.simulation.simulator import SimulationConfig
    return declared(ModelError), declared(SimulationConfig, "disturbance")


def add_model_error_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("model error of the plant (the controller keeps the nominal model)")
    model_error, disturbance = _model_error_parameters()
    add_parameter_arguments(group, model_error + disturbance)


def model_error_from_args(args):
    """The ModelError the options give; exits 2 on a bad value (--disturbance is read by the caller)."""
    from aerial_cap_planner.core.model.robot import ModelError
    model_error, disturbance = _model_error_parameters()
    parameter_values(args, disturbance)
    return ModelError(**parameter_values(args, model_error))


def add_lockstep_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--wall-clock", action="store_true",
                        help="simulator on the wall clock (hardware-like timing) instead of lockstep with the "
                             "controller (the default: the executed closed loop is the predicted one)")


def simulator_parameters(args) -> dict:
    """-p overrides of simulator_node for --wall-clock and --real-time-factor (0: as fast as possible, lockstep)."""
    lockstep = not args.wall_clock
    rtf = getattr(args, "real_time_factor", None)
    if rtf is not None and not (rtf > 0 or (lockstep and rtf == 0)):
        fail("--real-time-factor must be > 0 (or 0, as fast as possible, in lockstep)")
    return {"lockstep": lockstep, **({"real_time_factor": rtf} if rtf is not None else {})}


def fail(message: str, status: int = 2):
    print(f"aerial-cap: {message}", file=sys.stderr)
    raise SystemExit(status)


def write_json(path: Path, data) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1, default=_jsonable))


def _jsonable(value):
    import numpy as np
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


def add_parameter_arguments(parser, parameters, defaults: dict | None = None, prefix: str = "") -> None:
    """One option per declared parameter (core/parameters.py): `--<prefix><name>` with its type, choices, default,
    unit and check in the help. `defaults` overrides a default by parameter name; None there means "not given"
    (the option then leaves the value to its receiver, e.g. a node's parameter file)."""
    defaults = defaults or {}
    for p in parameters:
        default = defaults.get(p.name, p.default)
        shown = "the node's parameter file" if default is None else " ".join(map(str, _listed(default)))
        vector = isinstance(p.default, (tuple, list))
        kind = float if vector else type(p.default)
        parser.add_argument(f"--{(prefix + p.name).replace('_', '-')}", dest=prefix + p.name, default=default,
                            type=None if kind is str else kind, choices=p.choices,
                            nargs=len(p.default) if vector else None,
                            metavar=None if p.choices else {int: "N", float: "X", str: "NAME"}[kind],
                            help=f"{p.description()}; default {shown}")


def _listed(value) -> tuple:
    return tuple(value) if isinstance(value, (tuple, list)) else (value,)


def parameter_values(args, parameters, prefix: str = "") -> dict:
    """{field: value} of the given options (None ones left out), each checked against its declaration; exits with
    status 2 and the reason on a bad value."""
    from aerial_cap_planner.core.parameters import ParameterError
    out = {}
    for p in parameters:
        value = getattr(args, prefix + p.name)
        if value is None:
            continue
        try:
            out[p.field] = p.convert(value)
        except ParameterError as exc:
            fail(f"--{(prefix + p.name).replace('_', '-')}: {exc}")
    return out
