"""`aerial-cap benchmark --halls N [N ...]`: planning cost against plant size, on floor-inspection halls.

Each run is its own scene: the hall of N columns drawn with the run's seed (`core/scene/halls.py`), planned with
the same seed. Per run: the per-scene part of the lead (its grids, built by the warm-up before the clock starts,
`lead_cache.py`) timed apart, one query's planning time, the planned trajectory's duration, their ratio
(milliseconds of planning per second of planned motion), the lead's share of the planning time, and the
simulate-once floor: the time of re-executing the final trajectory once through the same closed loop (the
re-execution check, which also gives the deviation from the prediction). A table per size and one over the
sizes (medians) is printed and written as Markdown and JSON.
"""
from __future__ import annotations

import time
from dataclasses import asdict, replace

from aerial_cap_planner.commands.options import fail, write_json

_WORKER: dict = {}


def _init(config, shortcut_attempts) -> None:
    from ompl import util as ou
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    _WORKER.update(config=config, shortcut=shortcut_attempts)


def _work(job: tuple[int, int]) -> dict:
    from aerial_cap_planner.core.plan.verification import replay_from_file_samples
    from aerial_cap_planner.core.planning.ompl_planner import simple_setup
    from aerial_cap_planner.core.planning.planner import ControlAwarePlanner
    from aerial_cap_planner.core.planning.shortcut import ShortcutConfig, shortcut
    from aerial_cap_planner.core.scene.halls import load_hall
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    columns, seed = job
    config = replace(_WORKER["config"], seed=seed)
    t0 = time.perf_counter()
    scenario = load_hall(columns, seed)
    loop = ClosedLoop.build(scenario)
    start = loop.start_state()
    scene_s = time.perf_counter() - t0
    planner = ControlAwarePlanner(loop, config)
    t0 = time.perf_counter()
    planner.warm_up(start)           # kernels, and the lead's per-scene grids (fast lead)
    warm_up_s = time.perf_counter() - t0
    setup, ompl_planner = simple_setup(loop, start, scenario.goal, config)
    setup.solve(config.time_limit + 1.0)
    plan = ompl_planner.last_plan
    stats = plan.stats
    record = {"columns": columns, "obstacles": len(scenario.obstacles) - 5, "seed": seed, "success": plan.success,
              "failure_reason": plan.failure_reason, "scene_s": scene_s, "warm_up_s": warm_up_s,
              "grid_build_s": getattr(planner, "lead_build_s", None), "planning_time_s": stats.planning_time_s,
              "lead_s": stats.time_s.get("guide", 0.0), "iterations": stats.iterations,
              "lead": dict(stats.guide)}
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
    """Medians over the runs of one size (planning time over all runs; the ratios over the successes)."""
    ok = [r for r in records if r["success"]]
    ratio = [1e3 * r["planning_time_s"] / r["trajectory_time_s"] for r in ok]
    floor = [1e3 * r["floor_s"] / r["final_trajectory_time_s"] for r in ok]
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
            "over_floor": _median(a / b for a, b in zip(ratio, floor)),
            "replay_max_tip_deviation_m": max((r["replay"]["max_tip_deviation_m"] for r in ok), default=None),
            "replay_all_valid": all(r["replay"]["valid"] for r in ok)}


def markdown(config, sizes: dict[int, dict], seeds: list[int]) -> str:
    lines = [f"### Halls at one column per 2.5 m^2 (seeds {seeds[0]}..{seeds[-1]}, lead {config.lead}, guide "
             f"{config.guide}, time limit {config.time_limit:g} s): medians", "",
             "| hall (columns) | successes | planning time [s] | trajectory time [s] | planning per motion [ms/s] "
             "(max) | lead's share [%] (max) | lead per query [s] | grid build, once per scene [s] (max) | "
             "simulate-once floor [ms/s] | planning / floor | re-execution max tip deviation |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, t in sizes.items():
        share = None if t["lead_share"] is None else 100 * t["lead_share"]
        share_max = None if t["lead_share_max"] is None else 100 * t["lead_share_max"]
        valid = "all valid" if t["replay_all_valid"] else "NOT all valid"
        deviation = ("-" if t["replay_max_tip_deviation_m"] is None else
                     f"{t['replay_max_tip_deviation_m']:.1e} m, {valid}")
        lines.append(f"| {n} ({_fmt(t['columns'], 0)}) | {t['successes']}/{t['runs']} | {_fmt(t['planning_time_s'])} | "
                     f"{_fmt(t['trajectory_time_s'], 1)} | {_fmt(t['ms_per_s'], 1)} ({_fmt(t['ms_per_s_max'], 1)}) | "
                     f"{_fmt(share, 1)} ({_fmt(share_max, 1)}) | {_fmt(t['lead_s'], 3)} | "
                     f"{_fmt(t['grid_build_s'])} ({_fmt(t['grid_build_max_s'])}) | {_fmt(t['floor_ms_per_s'], 2)} | "
                     f"{_fmt(t['over_floor'], 1)} | {deviation} |")
    first, last = sizes[min(sizes)], sizes[max(sizes)]
    if len(sizes) > 1 and first["ms_per_s"] and last["ms_per_s"]:
        lines += ["", f"Planning per second of motion, {max(sizes)} against {min(sizes)} columns: "
                      f"{last['ms_per_s'] / first['ms_per_s']:.2f} x (medians)."]
    return "\n".join(lines) + "\n"


def run_halls(args, config) -> int:
    """The scaling benchmark: `--runs` seeds from `--seed` per hall size of `--halls`."""
    from aerial_cap_planner.runs import run_parallel
    if any(n < 1 for n in args.halls):
        fail("--halls: every size must be >= 1 column")
    if args.goal is not None:
        fail("--goal does not apply to --halls (each hall has its start and goal at opposite ends)")
    seeds = list(range(args.seed, args.seed + args.runs))
    jobs = [(n, s) for n in args.halls for s in seeds]
    records = run_parallel(jobs, _init, (config, args.shortcut), _work, "benchmark halls",
                           note=lambda r: f"{r['columns']} columns seed {r['seed']}: "
                                          f"{'ok' if r['success'] else 'failed'} {r['planning_time_s']:.2f} s",
                           processes=args.processes, backend=args.backend, address=args.address)
    sizes = {n: summarize_size([r for r in records if r["columns"] == n]) for n in args.halls}
    text = markdown(config, sizes, seeds)
    args.out.mkdir(parents=True, exist_ok=True)
    name = f"benchmark_halls_{'_'.join(map(str, args.halls))}_lead_{config.lead}" + (
        f"_guide_{config.guide}" if config.guide != "lead" else "")
    (args.out / f"{name}.md").write_text(text)
    write_json(args.out / f"{name}.json", {"config": asdict(config), "halls": args.halls, "seeds": seeds,
                                           "summaries": {str(n): t for n, t in sizes.items()}, "runs": records})
    print(text)
    print(f"wrote {args.out}/{name}.md and .json")
    return 0 if all(t["successes"] == t["runs"] for t in sizes.values()) else 1
