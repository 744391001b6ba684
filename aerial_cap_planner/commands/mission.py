"""`aerial-cap mission`: plan an inspection mission (a tour of contact points on several surfaces, docs/file_formats.md
"Mission file"); writes DIR/mission.json, DIR/legs/NN_<target>.json (the plan format) and DIR/mission.png."""
from __future__ import annotations

import argparse
from pathlib import Path

from aerial_cap_planner.commands.options import add_parameter_arguments, fail, parameter_values

FLIGHT_CHOICES = ("rrt", "routes")     # core/mission/flight.py FLIGHT_MODES (not imported: the CLI starts lazily)


def mission_parameters():
    """The planner's options the slides use: seed, budget per slide, iterations."""
    from aerial_cap_planner.core.parameters import declared
    from aerial_cap_planner.core.planning.planner import PlannerConfig
    return declared(PlannerConfig, "seed", "time_limit", "max_iterations")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mission-file", type=Path, required=True, metavar="PATH",
                        help="the mission YAML (e.g. config/missions/inspection_plant.yaml)")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--order", choices=("given", "optimize"), default=None,
                        help="visiting order; default: the mission file's `order`")
    add_parameter_arguments(parser, mission_parameters())
    parser.add_argument("--shortcut", type=int, default=30, metavar="N",
                        help="control-aware shortcut attempts on every slide's plan (0: none); default 30")
    parser.add_argument("--flight", choices=FLIGHT_CHOICES, default="rrt",
                        help="a lift whose straight flight is invalid: rrt searches the free flight with the "
                             "control-aware RRT (default); routes tries the fixed detours instead (the ablation)")
    parser.add_argument("--compare-given", action="store_true",
                        help="with order optimize: also plan the file's order, for its planned cost in mission.json")
    parser.add_argument("--no-verify", action="store_true",
                        help="skip re-executing the written legs from their files (the deviation from the "
                             "prediction goes to mission.json `reexecution`)")


def run(args) -> int:
    from dataclasses import replace

    from aerial_cap_planner.core.config import ConfigError
    from aerial_cap_planner.core.mission.file import load_mission
    from aerial_cap_planner.core.mission.legs import Legs
    from aerial_cap_planner.core.mission.record import read_legs, reexecute, write_mission
    from aerial_cap_planner.core.mission.runner import plan_mission
    from aerial_cap_planner.core.planning.planner import PlannerConfig
    from aerial_cap_planner.mission_plots import mission_figure

    try:
        mission = load_mission(args.mission_file)
    except ConfigError as exc:
        fail(f"invalid mission file {args.mission_file}: {exc}")
    if args.order is not None:
        mission = replace(mission, order=args.order)
    config = PlannerConfig(**parameter_values(args, mission_parameters()))
    if args.shortcut < 0:
        fail(f"--shortcut must be >= 0, got {args.shortcut}")
    legs = Legs(mission.scenario, config, shortcut_attempts=args.shortcut, flight=args.flight)
    surfaces = sorted({t.surface for t in mission.targets})
    print(f"mission {args.mission_file}: {len(mission.targets)} targets on {len(surfaces)} surfaces of "
          f"{mission.scenario.name!r} ({', '.join(surfaces)}), order {mission.order}, seed {config.seed}", flush=True)
    count = len(mission.targets) + (mission.return_to is not None)

    def progress(leg, outcome):
        head = f"[{outcome.order + 1}/{count}] {outcome.name} on {outcome.surface}"
        flight = f" ({outcome.flight} flight)" if outcome.flight else ""
        if outcome.reached:
            print(f"{head}: {outcome.arrive}{flight}, planned in {outcome.planning_time_s:.2f} s, "
                  f"leg {outcome.leg_duration_s:.1f} s, "
                  f"dwell error {1e3 * (outcome.dwell_max_tip_error_m or 0.0):.3f} mm", flush=True)
        else:
            print(f"{head}: NOT REACHED after {outcome.planning_time_s:.2f} s: {outcome.reason}", flush=True)

    def announce(names, ordering):
        if ordering is not None:
            print(f"optimized order ({ordering['estimate']} estimate, {ordering['time_s']:.2f} s): {' '.join(names)}; "
                  f"estimated mission {ordering['estimated_cost_s']:.1f} s, the given order "
                  f"{ordering['given_estimated_cost_s']:.1f} s", flush=True)

    result = plan_mission(mission, config, on_leg=progress, legs=legs, on_order=announce)
    if result.ordering is not None and args.compare_given:
        print("planning the given order too (--compare-given) ...", flush=True)
        given = plan_mission(mission, config, order=[t.name for t in mission.targets], legs=legs)
        result.ordering["given_planned_cost_s"] = given.duration
        result.ordering["given_reached"] = given.statistics()["reached"]
    if result.ordering is not None:
        o = result.ordering
        print(f"planned mission {o['planned_cost_s']:.1f} s (estimated {o['estimated_cost_s']:.1f} s); given order: "
              f"estimated {o['given_estimated_cost_s']:.1f} s"
              + (f", planned {o['given_planned_cost_s']:.1f} s" if o["given_planned_cost_s"] is not None else ""),
              flush=True)
    path = write_mission(args.out, result, mission, config)
    s = result.statistics()
    print(f"{s['reached']}/{s['targets']} targets reached{'' if s['stopped'] is None else ' (' + s['stopped'] + ')'};"
          f" planned in {s['planning_time_s']:.2f} s (first leg ready after {s['first_leg_ready_s'] or 0.0:.2f} s,"
          f" warm-up {s['warm_up_s']:.1f} s not counted); mission {s['mission_duration_s']:.1f} s", flush=True)
    if not args.no_verify and result.legs:
        replayed = reexecute(mission, read_legs(path), legs)
        replayed.pop("motion")
        _add_to_json(path, "reexecution", replayed)
        print(f"re-executed from the leg files: max tip deviation {replayed['max_tip_deviation_m']:.1e} m, "
              f"{'valid' if replayed['valid'] else 'INVALID: ' + str(replayed['violation'])}", flush=True)
    figure = mission_figure(args.out / "mission.png", mission, result,
                            f"{mission.scenario.name}: {s['reached']}/{s['targets']} targets, "
                            f"mission {s['mission_duration_s']:.0f} s")
    print(f"wrote {path}, {args.out / 'legs'}/ ({len(result.legs)} legs) and {figure}")
    return 0 if result.complete else 2


def _add_to_json(path: Path, key: str, value) -> None:
    import json
    data = json.loads(path.read_text())
    data[key] = value
    path.write_text(json.dumps(data, allow_nan=False, indent=1))
