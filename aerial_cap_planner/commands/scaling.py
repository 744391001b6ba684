"""The scaling figures: planning cost against plant size (`aerial-cap benchmark --halls N [N ...]`), and the same
figures on named scenes (`benchmark --scaling` with `--scenario`, `--scenario-file` or `--suite`).

Each hall run is its own scene: the hall of N columns drawn with the run's seed (`core/scene/halls.py`), planned
with the same seed; a named scene is loaded by every run (its grids, cached per process, built by the first run of
each worker). Per run: the per-scene part of the lead (its grids, built by the warm-up before the clock starts,
`lead_cache.py`) timed apart, one query's planning time, the planned trajectory's duration, their ratio
(milliseconds of planning per second of planned motion), the lead's share of the planning time, and the
simulate-once floor: the time of re-executing the final trajectory once through the same closed loop (the
re-execution check, which also gives the deviation from the prediction). A table per size (or scene) and one over
them (medians) is printed and written as Markdown and JSON.
"""
from __future__ import annotations

import time
from dataclasses import asdict, replace

from aerial_cap_planner.commands.options import fail, write_json

_WORKER: dict = {}


def _init(config, shortcut_attempts, clearance=None, yaw=None, goal=None) -> None:
    from ompl import util as ou
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    _WORKER.update(config=config, shortcut=shortcut_attempts, clearance=clearance, yaw=yaw, goal=goal)


def _scene(label, seed: int):
    """The scenario of a job: a hall (int: its columns, drawn with `seed`), a shipped scenario's name or a file."""
    from aerial_cap_planner.commands.plan import apply_clearance
    from aerial_cap_planner.core.scene.halls import load_hall
    from aerial_cap_planner.core.scene.scenario import load_scenario
    if isinstance(label, int):
        hall = load_hall(label, seed)
        return hall, len(hall.obstacles) - 5           # the floor and the 4 walls are not columns
    kind, ref = label
    scenario = load_scenario(path=ref) if kind == "file" else load_scenario(ref)
    scenario = apply_clearance(scenario, _WORKER["clearance"], _WORKER["yaw"])
    return scenario, len(scenario.obstacles)


def _work(job: tuple) -> dict:
    """One run: the scene, the warm-up (kernels and the lead's grids, timed apart), one planning query, the
    shortcut if asked, and the re-execution of the final plan (the simulate-once floor)."""
    from aerial_cap_planner.core.plan.verification import replay_from_file_samples
    from aerial_cap_planner.core.planning.ompl_planner import simple_setup
    from aerial_cap_planner.core.planning.planner import ControlAwarePlanner
    from aerial_cap_planner.core.planning.shortcut import ShortcutConfig, shortcut
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    label, seed = job
    config = replace(_WORKER["config"], seed=seed)
    t0 = time.perf_counter()
    scenario, obstacles = _scene(label, seed)
    loop = ClosedLoop.build(scenario)
    start = loop.start_state()
    scene_s = time.perf_counter() - t0
    planner = ControlAwarePlanner(loop, config)
    t0 = time.perf_counter()
    planner.warm_up(start)           # kernels, and the lead's per-scene grids (fast lead)
    warm_up_s = time.perf_counter() - t0
    goal = _WORKER["goal"] if _WORKER["goal"] is not None else scenario.goal
    setup, ompl_planner = simple_setup(loop, start, goal, config)
    setup.solve(config.time_limit + 1.0)
    plan = ompl_planner.last_plan
    stats = plan.stats
    record = {"scene": label if isinstance(label, int) else label[1], "obstacles": obstacles, "seed": seed,
              "success": plan.success, "failure_reason": plan.failure_reason, "scene_s": scene_s,
              "warm_up_s": warm_up_s, "grid_build_s": getattr(planner, "lead_build_s", None),
              "planning_time_s": stats.planning_time_s, "lead_s": stats.time_s.get("guide", 0.0),
              "iterations": stats.iterations, "lead": dict(stats.guide)}
    if isinstance(label, int):
        record["columns"] = label
    if plan.success:
        record["trajectory_time_s"] = stats.trajectory_time_s
        if _WORKER["shortcut"]:
            plan = shortcut(ControlAwarePlanner(loop, config), plan,
                            ShortcutConfig(attempts=_WORKER["shortcut"], seed=seed))
        t0 = time.perf_counter()
        record["replay"] = replay_from_file_samples(loop, plan)
        record["floor_s"] = time.perf_counter() - t0
        record["final_trajectory_time_s"] = plan.stats.trajectory_time_s
    return record


def _median(values):
    import numpy as np
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def _fmt(value, digits=2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def summarize_size(records: list[dict]) -> dict:
    """Medians over the runs of one size or scene (planning time over all runs; the ratios over the successes)."""
    ok = [r for r in records if r["success"]]
    ratio = [1e3 * r["planning_time_s"] / r["trajectory_time_s"] for r in ok]
    floor = [1e3 * r["floor_s"] / r["final_trajectory_time_s"] for r in ok]
    over = [a / b for a, b in zip(ratio, floor)]
    return {"runs": len(records), "successes": len(ok),
            "columns": _median(r["obstacles"] for r in records),
            "planning_time_s": _median(r["planning_time_s"] for r in records),
            "trajectory_time_s": _median(r["trajectory_time_s"] for r in ok),
            "ms_per_s": _median(ratio), "ms_per_s_max": max(ratio) if ratio else None,
            "lead_share": _median(r["lead_s"] / r["planning_time_s"] for r in records),
            "lead_share_max": max((r["lead_s"] / r["planning_time_s"] for r in records), default=None),
            "lead_s": _median(r["lead_s"] for r in records),
            "grid_build_s": _median(r["grid_build_s"] for r in records),
            "grid_build_max_s": max((r["grid_build_s"] for r in records if r["grid_build_s"] is not None),
                                    default=None),
            "floor_ms_per_s": _median(floor),
            "over_floor": _median(over), "over_floor_max": max(over) if over else None,
            "replay_max_tip_deviation_m": max((r["replay"]["max_tip_deviation_m"] for r in ok), default=None),
            "replay_all_valid": all(r["replay"]["valid"] for r in ok)}


def markdown(config, sizes: dict, seeds: list[int], title: str | None = None) -> str:
    """The table of `sizes` (hall size or scene name -> summarize_size); halls when every key is an int."""
    halls = all(isinstance(n, int) for n in sizes)
    title = title or (f"Halls at one column per 2.5 m^2 (seeds {seeds[0]}..{seeds[-1]}" if halls else
                      f"Scenes (seeds {seeds[0]}..{seeds[-1]}")
    lines = [f"### {title}, lead {config.lead}, guide {config.guide}, time limit {config.time_limit:g} s): medians", "",
             f"| {'hall (columns)' if halls else 'scene (obstacles)'} | successes | planning time [s] | trajectory "
             "time [s] | planning per motion [ms/s] (max) | lead's share [%] (max) | lead per query [s] | grid build, "
             "once per scene [s] (max) | simulate-once floor [ms/s] | planning / floor (max) | re-execution max tip "
             "deviation |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, t in sizes.items():
        share = None if t["lead_share"] is None else 100 * t["lead_share"]
        share_max = None if t["lead_share_max"] is None else 100 * t["lead_share_max"]
        valid = "all valid" if t["replay_all_valid"] else "NOT all valid"
        deviation = ("-" if t["replay_max_tip_deviation_m"] is None else
                     f"{t['replay_max_tip_deviation_m']:.1e} m, {valid}")
        name = n if halls else f"`{n}`"
        lines.append(f"| {name} ({_fmt(t['columns'], 0)}) | {t['successes']}/{t['runs']} | "
                     f"{_fmt(t['planning_time_s'])} | "
                     f"{_fmt(t['trajectory_time_s'], 1)} | {_fmt(t['ms_per_s'], 1)} ({_fmt(t['ms_per_s_max'], 1)}) | "
                     f"{_fmt(share, 1)} ({_fmt(share_max, 1)}) | {_fmt(t['lead_s'], 3)} | "
                     f"{_fmt(t['grid_build_s'])} ({_fmt(t['grid_build_max_s'])}) | {_fmt(t['floor_ms_per_s'], 2)} | "
                     f"{_fmt(t['over_floor'], 1)} ({_fmt(t['over_floor_max'], 1)}) | {deviation} |")
    if halls and len(sizes) > 1:
        first, last = sizes[min(sizes)], sizes[max(sizes)]
        if first["ms_per_s"] and last["ms_per_s"]:
            lines += ["", f"Planning per second of motion, {max(sizes)} against {min(sizes)} columns: "
                          f"{last['ms_per_s'] / first['ms_per_s']:.2f} x (medians)."]
    return "\n".join(lines) + "\n"


def _run(args, config, labels: list, keys: list, name: str, extra: dict, init_args: tuple) -> int:
    from aerial_cap_planner.runs import run_parallel
    seeds = list(range(args.seed, args.seed + args.runs))
    jobs = [(label, s) for label in labels for s in seeds]
    records = run_parallel(jobs, _init, init_args, _work, "benchmark " + name.removeprefix("benchmark_"),
                           note=lambda r: f"{r['scene']}{' columns' if 'columns' in r else ''} seed {r['seed']}: "
                                          f"{'ok' if r['success'] else 'failed'} {r['planning_time_s']:.2f} s",
                           processes=args.processes, backend=args.backend, address=args.address)
    sizes = {key: summarize_size([r for r in records if r["scene"] == key]) for key in keys}
    text = markdown(config, sizes, seeds)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{name}.md").write_text(text)
    write_json(args.out / f"{name}.json", {"config": asdict(config), **extra, "seeds": seeds,
                                           "summaries": {str(n): t for n, t in sizes.items()}, "runs": records})
    print(text)
    print(f"wrote {args.out}/{name}.md and .json")
    return 0 if all(t["successes"] == t["runs"] for t in sizes.values()) else 1


def run_halls(args, config) -> int:
    """The scaling benchmark: `--runs` seeds from `--seed` per hall size of `--halls`."""
    if any(n < 1 for n in args.halls):
        fail("--halls: every size must be >= 1 column")
    if args.goal is not None:
        fail("--goal does not apply to --halls (each hall has its start and goal at opposite ends)")
    name = f"benchmark_halls_{'_'.join(map(str, args.halls))}_lead_{config.lead}" + (
        f"_guide_{config.guide}" if config.guide != "lead" else "")
    return _run(args, config, list(args.halls), list(args.halls), name, {"halls": args.halls},
                (config, args.shortcut))


def run_scenes(args, config, variant: str) -> int:
    """`--scaling`: the halls' figures on the scenario, the file or every scene of the suite the options name."""
    from aerial_cap_planner.commands.benchmark import _check_start
    from aerial_cap_planner.commands.options import load_scenario_from_args, suite_scenarios
    from aerial_cap_planner.commands.plan import apply_clearance
    from aerial_cap_planner.core.scene.scenario import load_scenario
    if args.suite:
        if args.goal is not None:
            fail("--goal does not apply to a suite (each scenario has its own goal)")
        labels = [("name", n) for n in suite_scenarios(args.suite)]
        scenarios = [load_scenario(n) for _, n in labels]
        stem = f"suite_{args.suite}"
    else:
        scenario = load_scenario_from_args(args)
        labels = [("file", str(args.scenario_file)) if args.scenario_file else ("name", scenario.name)]
        scenarios = [scenario]
        stem = scenario.name
    for scenario in scenarios:
        scenario = apply_clearance(scenario, args.clearance, args.yaw)
        if args.goal is None and scenario.goal is None:
            fail(f"scenario {scenario.name!r} has no default goal: give --goal X Y Z")
        _check_start(scenario)
    goal = None if args.goal is None else list(map(float, args.goal))
    return _run(args, config, labels, [ref for _, ref in labels], f"benchmark_scaling_{stem}{variant}",
                {"scenes": [ref for _, ref in labels]}, (config, args.shortcut, args.clearance, args.yaw, goal))
