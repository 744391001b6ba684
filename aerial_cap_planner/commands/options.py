"""Options and helpers shared by the subcommands."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_scenario_arguments(parser: argparse.ArgumentParser, default: str | None = "pipe") -> None:
    group = parser.add_mutually_exclusive_group(required=default is None)
    group.add_argument("--scenario", default=None, metavar="NAME",
                       help="a shipped scenario (config/scenarios/NAME.yaml)"
                       + (f"; default {default}" if default else ""))
    group.add_argument("--scenario-file", type=Path, metavar="PATH", help="any scenario YAML file")
    parser.set_defaults(default_scenario=default)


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


def add_model_error_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("model error of the plant (the controller keeps the nominal model)")
    group.add_argument("--mass-scale", type=float, default=1.0, help="every body's mass x this")
    group.add_argument("--inertia-scale", type=float, default=1.0, help="vehicle rotational inertia x this")
    group.add_argument("--com-offset", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("X", "Y", "Z"),
                       help="vehicle CoM offset in the body frame [m]")
    group.add_argument("--disturbance", type=float, nargs=6, default=(0.0,) * 6,
                       metavar=("FX", "FY", "FZ", "TX", "TY", "TZ"),
                       help="constant world-frame wrench on the vehicle [N, N m]")


def model_error_from_args(args):
    from aerial_cap_planner.core.model.robot import ModelError
    return ModelError(args.mass_scale, args.inertia_scale, tuple(args.com_offset))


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
