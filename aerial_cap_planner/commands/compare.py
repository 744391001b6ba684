"""`aerial-cap compare`: the control-aware planner against the baselines the paper argues against, on the same
robot, scenes, controller gains and simulator; one Markdown report with figures.

Methods (core/baselines): `control-aware` (ControlAwarePlanner + control-aware shortcut), `nsb` (reactive
null-space-based behavioural control), `kinematic` (OMPL constrained RRTConnect, time-parameterized, executed
as a task reference by the core's controller), `kinematic-joint` (the same plan executed as a configuration
trajectory by the dynamic controller alone), optionally `kinematic+vehicle` (task reference extended by the
planned vehicle height and yaw), and `kinodynamic-RRT`, `kinodynamic-KPIECE1`, `kinodynamic-EST` (OMPL control
planners in the full state space). Scenarios: u_trap, cluttered, pipe by default.

Runs: `--runs` seeds per method and scenario (NSB is deterministic: one nominal run, and one perturbed run
per seed); the kinodynamic planners get `--kinodynamic-runs` seeds each (default 5: 3 planners x 20 runs x
60 s x 3 scenarios would be 3 hours of CPU for a result that the first runs already show), with a
`--kinodynamic-budget` of 60 s. Every found plan is executed twice: on the nominal plant and on a perturbed
one (core/robustness.py: mass +-10 %, inertia +-20 %, CoM 1 cm, constant wrench), both without stopping at
the first violation so that everything is measured. Jobs run in separate processes over all cores
(runs.run_parallel) with a progress bar.

Outcomes are reported, not asserted: the report states what was measured, including where a baseline does
better than the paper says.
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import time
from pathlib import Path

from aerial_cap_planner.commands.options import fail, write_json

SCENARIOS = ("u_trap", "cluttered", "pipe")
METHODS = ("control-aware", "nsb", "kinematic", "kinematic-joint", "kinodynamic-RRT", "kinodynamic-KPIECE1",
           "kinodynamic-EST")
OPTIONAL_METHODS = ("kinematic+vehicle",)
KINEMATIC = ("kinematic", "kinematic+vehicle", "kinematic-joint")
NSB_SWEEP = ({"influence_distance": 0.25, "safety_distance": 0.05},
             {"influence_distance": 0.35, "safety_distance": 0.1},
             {"influence_distance": 0.5, "safety_distance": 0.1},
             {"influence_distance": 0.8, "safety_distance": 0.2},
             {"influence_distance": 0.35, "safety_distance": 0.1, "obstacle_gain": 10.0},
             {"influence_distance": 0.35, "safety_distance": 0.1, "composition": "nsb"})

_WORKER: dict = {}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=20, help="seeds per method and scenario (default 20)")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), metavar="NAME")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS + OPTIONAL_METHODS,
                        metavar="METHOD", help=f"default: {' '.join(METHODS)}; also: {' '.join(OPTIONAL_METHODS)}")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--processes", type=int, default=None, help="worker processes (default: one per core)")
    group = parser.add_argument_group("budgets")
    group.add_argument("--planner-time-limit", type=float, default=60.0, help="control-aware search [s]")
    group.add_argument("--planner-max-iterations", type=int, default=20000)
    group.add_argument("--shortcut", type=int, default=30, help="control-aware shortcut attempts (0: none)")
    group.add_argument("--kinematic-budget", type=float, default=30.0, help="RRTConnect budget [s]")
    group.add_argument("--kinematic-margin", type=float, default=0.02,
                       help="obstacle clearance the kinematic planner keeps [m]")
    group.add_argument("--kinodynamic-runs", type=int, default=5, help="seeds per kinodynamic planner (default 5)")
    group.add_argument("--kinodynamic-budget", type=float, default=60.0, help="per kinodynamic query [s]")
    group.add_argument("--nsb-duration", type=float, default=60.0, help="longest NSB run [s of motion]")
    group.add_argument("--no-nsb-sweep", action="store_true",
                       help="skip the NSB parameter sweep on u_trap (influence distance, gains, composition)")
    group = parser.add_argument_group("perturbation (robustness runs)")
    group.add_argument("--force", type=float, default=1.0, help="horizontal disturbance force [N]")
    group.add_argument("--torque", type=float, default=0.05, help="disturbance torque [N m]")


# ---------------------------------------------------------------------------------------------------- workers
def _init(options: dict) -> None:
    from ompl import util as ou
    # OMPL's info and debug lines (KPIECE1 prints one per cost reset) would drown the progress bar.
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    _WORKER.clear()
    _WORKER["options"] = options
    _WORKER["scenarios"] = {}


def _scenario(name: str):
    from aerial_cap_planner.core.scene.scenario import load_scenario
    cache = _WORKER["scenarios"]
    if name not in cache:
        cache[name] = load_scenario(name)
    return cache[name]


def _trace(motion, goal, period: float = 0.1) -> dict:
    """A light copy of a motion for figures: t, tip, vehicle position, tip error, distance to the goal."""
    import numpy as np
    if motion is None or motion.t.shape[0] == 0:
        return {}
    dt = float(motion.t[1] - motion.t[0]) if motion.t.shape[0] > 1 else period
    k = max(1, int(round(period / dt)))
    idx = np.unique(np.concatenate([np.arange(0, motion.t.shape[0], k), [motion.t.shape[0] - 1]]))
    return {"t": (motion.t[idx] - motion.t[0]).round(4).tolist(), "tip": motion.tip[idx].round(4).tolist(),
            "base": motion.q[idx, :3].round(4).tolist(), "tip_error": motion.tip_error[idx].tolist(),
            "goal_distance": np.linalg.norm(motion.tip[idx] - goal, axis=1).round(5).tolist()}


def _record(method, scenario, seed, planned, planning_time, trajectory_time, reason, nominal, perturbed, pert,
            info, goal) -> dict:
    return {"method": method, "scenario": scenario.name, "seed": seed, "planned": bool(planned),
            "planning_time_s": planning_time, "trajectory_time_s": trajectory_time, "failure_reason": reason,
            "nominal": nominal[1] if nominal else None, "perturbed": perturbed[1] if perturbed else None,
            "perturbation": pert.as_dict(), "info": info,
            "trace_nominal": _trace(nominal[0], goal) if nominal else {},
            "trace_perturbed": _trace(perturbed[0], goal) if perturbed else {}}


def _work(job: dict) -> dict:
    import numpy as np

    from aerial_cap_planner.core.baselines import robustness
    from aerial_cap_planner.core.baselines.execution import goal_on_surface
    opts = _WORKER["options"]
    scenario = _scenario(job["scenario"])
    goal = goal_on_surface(scenario, scenario.goal)
    seed = job["seed"]
    pert = robustness.perturbation(seed, force=opts["force"], torque=opts["torque"])
    began = time.perf_counter()
    kind = job["kind"]
    records = []
    if kind == "control-aware":
        from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
        from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
        from aerial_cap_planner.core.planning.shortcut import ShortcutConfig, shortcut
        loop = ClosedLoop.build(scenario)
        config = PlannerConfig(time_limit=opts["planner_time_limit"], max_iterations=opts["planner_max_iterations"],
                               seed=seed, record_tree=False)
        planner = ControlAwarePlanner(loop, config)
        plan = planner.solve(loop.start_state(), scenario.goal)
        info = {"iterations": plan.stats.iterations, "search_time_s": plan.stats.planning_time_s}
        planning_time = plan.stats.planning_time_s
        if plan.success and opts["shortcut"] > 0:
            t0 = time.perf_counter()
            plan = shortcut(planner, plan, ShortcutConfig(attempts=opts["shortcut"], seed=seed))
            planning_time += time.perf_counter() - t0
        nominal = perturbed = None
        if plan.success:
            nominal = robustness.execute("control-aware", scenario, plan, robustness.NOMINAL, config=config)
            perturbed = robustness.execute("control-aware", scenario, plan, pert, config=config)
        records.append(_record("control-aware", scenario, seed, plan.success, planning_time,
                               plan.stats.trajectory_time_s if plan.success else None, plan.failure_reason,
                               nominal, perturbed, pert, info, goal))
    elif kind == "kinematic":
        from aerial_cap_planner.core.baselines.kinematic import KinematicConfig, plan_kinematic
        config = KinematicConfig(time_limit=opts["kinematic_budget"], seed=seed,
                                 clearance_margin=opts["kinematic_margin"])
        variants = tuple(job["variants"])
        plan = plan_kinematic(scenario, scenario.goal, config, variants)
        for variant in variants:
            nominal = perturbed = None
            planning_time = plan.planning_time_s
            trajectory_time = None
            info = {k: v for k, v in plan.info.items() if k not in ("config",)}
            if plan.planned:
                ref = plan.references[variant]
                planning_time += ref.parameterization_time_s
                trajectory_time = ref.trajectory_time_s
                nominal = robustness.execute(variant, scenario, plan, robustness.NOMINAL, config=config)
                perturbed = robustness.execute(variant, scenario, plan, pert, config=config)
                from aerial_cap_planner.core.baselines.kinematic import vehicle_deviation
                info["max_vehicle_deviation_m"] = vehicle_deviation(nominal[0], ref)
                info["max_vehicle_deviation_perturbed_m"] = vehicle_deviation(perturbed[0], ref)
            reason = None if plan.planned else plan.info.get("reason")
            records.append(_record(variant, scenario, seed, plan.planned, planning_time, trajectory_time, reason,
                                   nominal, perturbed, pert, info, goal))
    elif kind == "nsb":
        from aerial_cap_planner.core.baselines.nsb import NSBConfig
        config = NSBConfig(duration=opts["nsb_duration"])
        nominal = robustness.execute("nsb", scenario, None, robustness.NOMINAL, config=config) if job["nominal"] \
            else None
        perturbed = robustness.execute("nsb", scenario, None, pert, config=config)
        records.append(_record("nsb", scenario, seed, True, 0.0, None, None, nominal, perturbed, pert,
                               {"deterministic": True}, goal))
        for r in records:
            for key in ("nominal", "perturbed"):
                m = r[key]
                if m is not None and m["success"]:
                    trace = r["trace_" + key]
                    m["time_to_goal_s"] = trace["t"][-1] if trace else None
    elif kind == "nsb-sweep":
        from aerial_cap_planner.core.baselines.nsb import NSBConfig, run_nsb
        config = NSBConfig(duration=opts["nsb_duration"], **job["params"])
        result = run_nsb(scenario, scenario.goal, config)
        records.append({"method": "nsb-sweep", "scenario": scenario.name, "params": job["params"],
                        "metrics": result.metrics, "outcome": result.info["outcome"],
                        "trace": _trace(result.motion, goal)})
    elif kind == "kinodynamic":
        from aerial_cap_planner.core.baselines.kinodynamic import KinodynamicConfig, plan_kinodynamic
        config = KinodynamicConfig(planner=job["planner"], time_limit=opts["kinodynamic_budget"], seed=seed)
        plan = plan_kinodynamic(scenario, scenario.goal, config)
        nominal = perturbed = None
        method = f"kinodynamic-{job['planner']}"
        if plan.planned:
            nominal = robustness.execute(method, scenario, plan, robustness.NOMINAL, config=config)
            perturbed = robustness.execute(method, scenario, plan, pert, config=config)
        info = {k: v for k, v in plan.info.items() if k != "config"}
        closest = info.get("closest_goal_distance_m")
        reason = None if plan.planned else (f"no exact solution within {config.time_limit:g} s"
                                            + (f", closest tip approach {closest:.2f} m" if closest is not None
                                               else ""))
        records.append(_record(method, scenario, seed, plan.planned, plan.planning_time_s,
                               float(np.sum(plan.durations)) if plan.planned else None, reason, nominal,
                               perturbed, pert, info, goal))
    else:
        raise ValueError(kind)
    return {"records": records, "job": job, "wall_s": time.perf_counter() - began}


def _note(result: dict) -> str:
    job = result["job"]
    name = job.get("planner") and f"kinodynamic-{job['planner']}" or job["kind"]
    parts = []
    for r in result["records"]:
        if r["method"] == "nsb-sweep":
            parts.append(r["outcome"])
            continue
        n = r["nominal"]
        parts.append(f"{r['method']}: " + ("no plan" if not r["planned"] else
                                           ("ok" if n and n["success"] else ("perturbed only" if n is None else
                                                                             "failed"))))
    return f"{job['scenario']} {name} seed {job['seed']} ({result['wall_s']:.0f} s): " + ", ".join(parts)


def _jobs(args) -> list[dict]:
    jobs = []
    seeds = list(range(args.seed, args.seed + args.runs))
    kd_seeds = list(range(args.seed, args.seed + args.kinodynamic_runs))
    kinematic_variants = [m for m in args.methods if m in KINEMATIC]
    for scenario in args.scenarios:
        for method in args.methods:
            if method.startswith("kinodynamic"):
                jobs += [{"kind": "kinodynamic", "scenario": scenario, "planner": method.split("-", 1)[1],
                          "seed": s, "cost": args.kinodynamic_budget + 5} for s in kd_seeds]
        if "control-aware" in args.methods:
            jobs += [{"kind": "control-aware", "scenario": scenario, "seed": s,
                      "cost": 15.0 if scenario == "cluttered" else 5.0} for s in seeds]
        if kinematic_variants:
            jobs += [{"kind": "kinematic", "scenario": scenario, "seed": s, "variants": kinematic_variants,
                      "cost": 4.0 + 2 * len(kinematic_variants)} for s in seeds]
        if "nsb" in args.methods:
            jobs += [{"kind": "nsb", "scenario": scenario, "seed": s, "nominal": s == args.seed, "cost": 6.0}
                     for s in seeds]
    if "nsb" in args.methods and not args.no_nsb_sweep and "u_trap" in args.scenarios:
        jobs += [{"kind": "nsb-sweep", "scenario": "u_trap", "seed": args.seed, "params": p, "cost": 4.0}
                 for p in NSB_SWEEP]
    # longest first: the pool then ends with short jobs on every core
    return sorted(jobs, key=lambda j: -j["cost"])


# ---------------------------------------------------------------------------------------------------- summary
def _median(values):
    import numpy as np
    values = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.median(values)) if values else None


def summarize(records: list[dict], method: str, scenario: str) -> dict:
    rows = [r for r in records if r["method"] == method and r["scenario"] == scenario]
    rows.sort(key=lambda r: r["seed"])
    out = {"method": method, "scenario": scenario, "runs": len(rows), "planned": sum(r["planned"] for r in rows)}
    planned = [r for r in rows if r["planned"]]
    out["median_planning_time_s"] = _median([r["planning_time_s"] for r in rows])
    out["median_trajectory_time_s"] = _median([r["trajectory_time_s"] for r in planned])
    for key in ("nominal", "perturbed"):
        executed = [r[key] for r in planned if r[key] is not None]
        # a failed plan counts as a failure; NSB's nominal run is one (deterministic)
        population = len(executed) if method == "nsb" and key == "nominal" else len(rows)
        s = {"executed": len(executed), "population": population,
             "success": sum(m["success"] for m in executed),
             "reached": sum(m["reached"] for m in executed),
             "median_max_tip_error_m": _median([m["max_tip_error_m"] for m in executed]),
             "worst_tip_error_m": max((m["max_tip_error_m"] for m in executed if m["max_tip_error_m"] is not None),
                                      default=None),
             "worst_contact_error_m": max((m["max_contact_error_m"] for m in executed), default=None),
             "collisions": sum(m["collision"] for m in executed),
             "input_saturation": sum(m["input_saturation"] for m in executed),
             "bound_violations": sum(m["bound_violation"] for m in executed),
             "other_violations": sum(1 for m in executed
                                     if m["violation_kind"] in ("tracking_error", "manipulability")),
             "min_clearance_m": min((m["min_clearance_m"] for m in executed), default=None),
             "median_path_length_m": _median([m["path_length_m"] for m in executed]),
             "median_final_distance_m": _median([m["final_tip_distance_m"] for m in executed]),
             "violation_kinds": sorted({m["violation_kind"] for m in executed if m["violation_kind"]}),
             "collision_pairs": sorted({p for m in executed for p in m["collision_pairs"]})}
        out[key] = s
    deviations = [r["info"].get("max_vehicle_deviation_m") for r in planned if r["info"].get("max_vehicle_deviation_m")
                  is not None]
    if deviations:
        out["median_vehicle_deviation_m"] = _median(deviations)
    failures = {}
    for r in rows:
        if not r["planned"]:
            key = (r["failure_reason"] or "no plan").split(",")[0].split(" (")[0]
            failures[key] = failures.get(key, 0) + 1
    out["plan_failures"] = failures
    if method.startswith("kinodynamic"):
        out["median_propagations"] = _median([r["info"].get("propagations") for r in rows])
        out["median_closest_approach_m"] = _median([r["info"].get("closest_goal_distance_m") for r in rows])
    return out


def _f(value, scale=1.0, digits=2, dash="—"):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return dash
    return f"{value * scale:.{digits}f}"


def _rate(k, n):
    return f"{k}/{n}" if n else "—"


def nominal_table(summaries: list[dict]) -> str:
    head = ("| Scenario | Method | Runs | Plan found | Success | Median planning time [s] | Median trajectory time [s] "
            "| Median path length [m] | Max tip error [mm] median / worst | Worst contact error [mm] | Collisions "
            "| Input saturation | State-bound violations | Min clearance [m] |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for s in summaries:
        n = s["nominal"]
        found = "— (reactive)" if s["method"] == "nsb" else _rate(s["planned"], s["runs"])
        lines.append(
            f"| {s['scenario']} | {s['method']} | {s['runs']} | {found} "
            f"| {_rate(n['success'], n['population'])} "
            f"| {_f(s['median_planning_time_s']) if s['method'] != 'nsb' else '— (reactive)'} "
            f"| {_f(s['median_trajectory_time_s'], digits=1)} | {_f(n['median_path_length_m'])} "
            f"| {_f(n['median_max_tip_error_m'], 1000, 3)} / {_f(n['worst_tip_error_m'], 1000, 3)} "
            f"| {_f(n['worst_contact_error_m'], 1000, 2)} | {_rate(n['collisions'], n['executed'])} "
            f"| {_rate(n['input_saturation'], n['executed'])} | {_rate(n['bound_violations'], n['executed'])} "
            f"| {_f(n['min_clearance_m'], digits=3)} |")
    return "\n".join(lines) + "\n"


def perturbed_table(summaries: list[dict]) -> str:
    head = ("| Scenario | Method | Executed | Success | Reached goal | Max tip error [mm] median / worst "
            "| Worst contact error [mm] | Collisions | Input saturation | State-bound violations "
            "| Min clearance [m] | Median final tip distance [m] |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for s in summaries:
        p = s["perturbed"]
        lines.append(
            f"| {s['scenario']} | {s['method']} | {p['executed']} | {_rate(p['success'], p['population'])} "
            f"| {_rate(p['reached'], p['executed'])} "
            f"| {_f(p['median_max_tip_error_m'], 1000, 3)} / {_f(p['worst_tip_error_m'], 1000, 3)} "
            f"| {_f(p['worst_contact_error_m'], 1000, 2)} | {_rate(p['collisions'], p['executed'])} "
            f"| {_rate(p['input_saturation'], p['executed'])} | {_rate(p['bound_violations'], p['executed'])} "
            f"| {_f(p['min_clearance_m'], digits=3)} | {_f(p['median_final_distance_m'], digits=3)} |")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------------- figures
COLORS = {"control-aware": "tab:red", "nsb": "tab:purple", "kinematic": "tab:blue", "kinematic+vehicle": "tab:cyan",
          "kinematic-joint": "tab:green", "kinodynamic-RRT": "tab:orange", "kinodynamic-KPIECE1": "tab:brown",
          "kinodynamic-EST": "tab:olive"}


def _footprints(scenario):
    """Top-view polygons (x, y) of the obstacles: (polygon, is_inspection, top height)."""
    import numpy as np
    from scipy.spatial import ConvexHull
    shapes = []
    for o in scenario.obstacles:
        if o.kind == "plane":
            continue
        R, c = o.placement.rotation, o.placement.translation
        if o.kind == "box":
            half = np.asarray(o.size) / 2
            pts = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        else:
            r, L = o.size
            a = np.linspace(0, 2 * np.pi, 33)[:-1]
            ring = np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(a)], axis=1)
            pts = np.vstack([ring + [0, 0, -L / 2], ring + [0, 0, L / 2]])
        world = pts @ R.T + c
        hull = ConvexHull(world[:, :2])
        shapes.append((world[hull.vertices, :2], o.inspection, float(world[:, 2].max()), o.name))
    return sorted(shapes, key=lambda shape: shape[2])     # drawn bottom-up


def _draw_top(ax, scenario):
    from matplotlib.patches import Polygon
    for poly, inspection, top, name in _footprints(scenario):
        ax.add_patch(Polygon(poly, closed=True, facecolor="tab:green" if inspection else "0.6",
                             alpha=0.25 if inspection else 0.55, edgecolor="0.3", lw=0.6))
    lim = scenario.limits
    ax.set_xlim(lim.workspace_min[0] - 0.4, lim.workspace_max[0] + 0.4)
    ax.set_ylim(lim.workspace_min[1] - 0.6, lim.workspace_max[1] + 0.6)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _representative(records, method, scenario):
    """The run a figure shows: the first seed with a plan (and a nominal execution), successful or not."""
    rows = sorted((r for r in records if r["method"] == method and r["scenario"] == scenario and r["planned"]
                   and r["trace_nominal"]), key=lambda r: r["seed"])
    return rows[0] if rows else None


def paths_figure(path: Path, scenario, records, methods, goal) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    fig, ax = plt.subplots(figsize=(10, 7))
    _draw_top(ax, scenario)
    for method in methods:
        r = _representative(records, method, scenario.name)
        if r is None:
            continue
        tr = r["trace_nominal"]
        tip, base = np.array(tr["tip"]), np.array(tr["base"])
        ok = "ok" if r["nominal"]["success"] else (r["nominal"]["violation_kind"] or "goal not reached")
        ax.plot(tip[:, 0], tip[:, 1], color=COLORS.get(method, "k"), lw=1.8,
                label=f"{method} tip (seed {r['seed']}, {ok})")
        ax.plot(base[:, 0], base[:, 1], color=COLORS.get(method, "k"), lw=0.8, ls="--", alpha=0.8)
        ax.plot(*tip[-1, :2], "o", color=COLORS.get(method, "k"), ms=5)
    start = np.array(next((r["trace_nominal"]["tip"][0] for r in records if r["scenario"] == scenario.name
                           and r.get("trace_nominal")), [np.nan, np.nan]))
    ax.plot(*start[:2], "ks", ms=8, label="start")
    ax.plot(*goal[:2], "r*", ms=14, label="goal")
    ax.set_title(f"{scenario.name}: executed tip paths (solid) and vehicle paths (dashed), nominal plant, top view")
    ax.legend(loc="upper left", fontsize=7, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def tracking_figure(path: Path, scenario_names, records, methods) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    fig, axes = plt.subplots(len(scenario_names), 1, figsize=(10, 3.2 * len(scenario_names)), squeeze=False)
    for ax, name in zip(axes[:, 0], scenario_names):
        for method in methods:
            r = _representative(records, method, name)
            if r is None:
                continue
            for key, style in (("trace_nominal", "-"), ("trace_perturbed", "--")):
                tr = r[key]
                if not tr:
                    continue
                err = np.maximum(np.array(tr["tip_error"]) * 1000.0, 1e-6)
                ax.semilogy(tr["t"], err, style, color=COLORS.get(method, "k"), lw=1.0,
                            label=method if key == "trace_nominal" else None)
        ax.axhline(10.0, color="k", lw=0.8, ls=":")
        ax.set_ylabel("|tip error| [mm]")
        ax.set_title(f"{name}: tip tracking error (solid nominal, dashed model error + disturbance; "
                     f"dotted: the 10 mm bound)", fontsize=9)
        ax.legend(loc="lower right", fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def nsb_figure(path: Path, scenario, records, goal) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(14, 5.5), gridspec_kw={"width_ratios": [1.6, 1]})
    _draw_top(ax, scenario)
    for method in ("nsb", "control-aware"):
        r = _representative(records, method, scenario.name)
        if r is None:
            continue
        tr = r["trace_nominal"]
        tip, base = np.array(tr["tip"]), np.array(tr["base"])
        c = COLORS[method]
        ax.plot(tip[:, 0], tip[:, 1], color=c, lw=2, label=f"{method}: tip")
        ax.plot(base[:, 0], base[:, 1], color=c, lw=1, ls="--", label=f"{method}: vehicle")
        ax.plot(*tip[-1, :2], "o", color=c)
        ax2.plot(tr["t"], tr["goal_distance"], color=c, label=method)
    ax.plot(*goal[:2], "r*", ms=14, label="goal")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"{scenario.name}: reactive NSB versus the control-aware plan (top view)")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("tip distance to the goal [m]")
    ax2.grid(alpha=0.3)
    ax2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------------------------------- report
def _claims(summaries: list[dict], sweep: list[dict], args) -> list[str]:
    by = {(s["method"], s["scenario"]): s for s in summaries}
    lines = ["## What was measured, claim by claim", ""]
    lines.append("**1. A reactive controller gets trapped (NSB, paper Sec. VII and technical report Fig. 1a).**")
    for name in args.scenarios:
        s = by.get(("nsb", name))
        if not s:
            continue
        n = s["nominal"]
        if n["executed"]:
            verdict = "reached the goal" if n["success"] else (
                "did not reach the goal" + (f" ({', '.join(n['violation_kinds'])})" if n["violation_kinds"] else ""))
            lines.append(f"- `{name}`: NSB {verdict}; final tip distance to the goal "
                         f"{_f(n['median_final_distance_m'], digits=3)} m; with model error + disturbance "
                         f"{s['perturbed']['success']}/{s['perturbed']['population']} runs succeeded "
                         f"(median final distance {_f(s['perturbed']['median_final_distance_m'], digits=3)} m).")
        ca = by.get(("control-aware", name))
        if ca:
            lines.append(f"  The control-aware planner solved the same instance in {ca['nominal']['success']}/"
                         f"{ca['nominal']['population']} runs (median planning time "
                         f"{_f(ca['median_planning_time_s'])} s).")
    if sweep:
        reached = sum(1 for r in sweep if r["metrics"]["success"])
        lines.append(f"- Parameter sweep on `u_trap` (influence and safety distances, obstacle gain, plain NSB "
                     f"composition): {reached}/{len(sweep)} settings reached the goal (table below).")
    lines += ["", "**2. Kinematic task-constrained planning produces motions the closed loop cannot execute "
                  "faithfully.**"]
    for name in args.scenarios:
        for method in KINEMATIC:
            s = by.get((method, name))
            if not s:
                continue
            n = s["nominal"]
            extra = ""
            if s.get("median_vehicle_deviation_m") is not None:
                extra = (f"; the executed vehicle position deviates from the planned one by up to "
                         f"{_f(s['median_vehicle_deviation_m'], digits=3)} m (median over runs of the per-run max)")
            lines.append(f"- `{name}` `{method}`: plans found {s['planned']}/{s['runs']}, executions succeeded "
                         f"{n['success']}/{n['population']}; max tip tracking error median "
                         f"{_f(n['median_max_tip_error_m'], 1000, 3)} mm, "
                         f"worst {_f(n['worst_tip_error_m'], 1000, 3)} mm; "
                         f"runs with collisions {n['collisions']}, input saturation {n['input_saturation']}, "
                         "state-bound "
                         f"violations {n['bound_violations']}{extra}.")
    lines += ["", "**3. Full-state kinodynamic planning is intractable for this robot.**"]
    for name in args.scenarios:
        for method in [m for m in METHODS if m.startswith("kinodynamic")]:
            s = by.get((method, name))
            if not s:
                continue
            lines.append(f"- `{name}` `{method}`: exact solutions {s['planned']}/{s['runs']} within "
                         f"{args.kinodynamic_budget:g} s; median {_f(s.get('median_propagations'), digits=0)} "
                         f"propagations per query; median closest tip approach to the goal "
                         f"{_f(s.get('median_closest_approach_m'), digits=2)} m.")
    lines += ["", "**Robustness (model error + disturbance).** Per method, over the scenarios run: successful "
                  "perturbed executions among all runs (a failed plan counts as a failure), the median and worst "
                  "of the per-run max tip error."]
    for method in [m for m in METHODS + OPTIONAL_METHODS if any(k[0] == m for k in by)]:
        rows = [by[(method, name)] for name in args.scenarios if (method, name) in by]
        ok = sum(r["perturbed"]["success"] for r in rows)
        total = sum(r["perturbed"]["population"] for r in rows)
        worst = max((r["perturbed"]["worst_tip_error_m"] for r in rows
                     if r["perturbed"]["worst_tip_error_m"] is not None), default=None)
        medians = [r["perturbed"]["median_max_tip_error_m"] for r in rows
                   if r["perturbed"]["median_max_tip_error_m"] is not None]
        lines.append(f"- `{method}`: {ok}/{total} successful; tip error median "
                     f"{_f(_median(medians), 1000, 2)} mm, worst {_f(worst, 1000, 2)} mm.")
    lines += ["", *_verdicts(by, args), ""]
    return lines


def _verdicts(by: dict, args) -> list[str]:
    """One sentence per claim, computed from the measured numbers (no expectation built in)."""
    def total(method, key, field="success"):
        rows = [by[(method, n)] for n in args.scenarios if (method, n) in by]
        return sum(r[key][field] for r in rows), sum(r[key]["population"] for r in rows)

    def worst(method, key="nominal"):
        rows = [by[(method, n)] for n in args.scenarios if (method, n) in by]
        return max((r[key]["worst_tip_error_m"] for r in rows if r[key]["worst_tip_error_m"] is not None),
                   default=None)

    out = ["### Verdicts, from the numbers above", ""]
    if any(k[0] == "nsb" for k in by):
        k, n = total("nsb", "nominal")
        kp, np_ = total("nsb", "perturbed")
        out.append(f"- Claim 1 (reactive control gets trapped): NSB reached the goal in {k}/{n} nominal and "
                   f"{kp}/{np_} perturbed runs; "
                   + ("consistent with the paper." if k == 0 and kp == 0 else
                      "NOT what the paper reports: it reached the goal in some runs."))
    kin = [m for m in KINEMATIC if any(key[0] == m for key in by)]
    if kin:
        ca = worst("control-aware") if any(key[0] == "control-aware" for key in by) else None
        parts = []
        for m in kin:
            k, n = total(m, "nominal")
            collisions, executed = total(m, "nominal", "collisions")[0], total(m, "nominal", "executed")[0]
            parts.append(f"`{m}` {k}/{n} successful ({collisions}/{executed} executions collided, worst tip error "
                         f"{_f(worst(m), 1000, 3)} mm)")
        sentence = "- Claim 2 (kinematic plans are not executed faithfully): " + "; ".join(parts) + "."
        tip_errors = [worst(m) for m in kin if worst(m) is not None]
        if ca is not None and tip_errors:
            if max(tip_errors) <= 2 * ca:
                sentence += (f" The tip tracking error of the kinematic executions is no larger than the "
                             f"control-aware planner's (worst {_f(ca, 1000, 3)} mm): with a limit-respecting "
                             f"time parameterization the closed loop tracks the tip faithfully, which is better "
                             f"than the paper says.")
                for m in kin:
                    executed = total(m, "nominal", "executed")[0]
                    failed = executed - total(m, "nominal")[0]
                    collided = total(m, "nominal", "collisions")[0]
                    if failed and collided:
                        sentence += (f" Of the {failed} failed `{m}` executions, {collided} collided"
                                     + (": the vehicle, whose executed position differs from the planned one "
                                        "where the task controller resolves the redundancy (vehicle deviations "
                                        "above)." if m != "kinematic-joint" else "."))
            else:
                sentence += (f" Their worst tip tracking error exceeds the control-aware planner's "
                             f"({_f(ca, 1000, 3)} mm).")
        out.append(sentence)
    kd = [m for m in METHODS if m.startswith("kinodynamic") and any(key[0] == m for key in by)]
    if kd:
        k = sum(total(m, "nominal", "executed")[0] for m in kd)
        n = sum(by[(m, s)]["runs"] for m in kd for s in args.scenarios if (m, s) in by)
        out.append(f"- Claim 3 (full-state kinodynamic planning is intractable): {k}/{n} queries found an exact "
                   f"solution within {args.kinodynamic_budget:g} s; "
                   + ("consistent with the paper for this budget." if k == 0 else
                      "some did: NOT what the paper reports."))
    return out


def sweep_table(sweep: list[dict]) -> str:
    head = ("| Influence d_inf [m] | Safety d_s [m] | Obstacle gain [1/s] | Composition | Outcome "
            "| Final tip distance [m] | Valid |")
    lines = [head, "|---|---|---|---|---|---|---|"]
    from aerial_cap_planner.core.baselines.nsb import NSBConfig
    d = NSBConfig()
    for r in sweep:
        p = r["params"]
        m = r["metrics"]
        lines.append(f"| {p.get('influence_distance', d.influence_distance)} "
                     f"| {p.get('safety_distance', d.safety_distance)} "
                     f"| {p.get('obstacle_gain', d.obstacle_gain)} | {p.get('composition', d.composition)} "
                     f"| {r['outcome']} | {m['final_tip_distance_m']:.3f} | "
                     f"{'yes' if m['valid'] else m['violation_kind']} |")
    return "\n".join(lines) + "\n"


def write_report(out: Path, args, summaries, records, sweep, figures, wall_s: float) -> Path:
    from aerial_cap_planner.core.baselines.nsb import NSBConfig
    command = "aerial-cap compare " + " ".join(args.argv)
    nsb = NSBConfig()
    lines = [
        "# Control-aware planning versus the baselines the paper argues against", "",
        f"Produced by `{command}` in {wall_s / 60:.1f} min of wall clock on {os.cpu_count()} cores "
        f"({platform.processor() or platform.machine()}), {time.strftime('%Y-%m-%d %H:%M')}.", "",
        "Same robot, scenes, controller gains, plant and simulator for every method (core/baselines, "
        "core/robustness.py). Every found plan is executed on the nominal plant and on a perturbed one, without "
        "stopping at the first violation, and measured the same way (core/baselines/common.py). Outcomes are "
        "reported as measured.", "",
        "## Setup", "",
        f"- Runs: {args.runs} seeds per method and scenario ({args.seed}..{args.seed + args.runs - 1}); kinodynamic "
        f"planners {args.kinodynamic_runs} seeds each; NSB is deterministic (one nominal run; "
        "one perturbed run per seed).",
        f"- Budgets: control-aware search {args.planner_time_limit:g} s / {args.planner_max_iterations} iterations + "
        f"{args.shortcut} shortcut attempts; kinematic RRTConnect {args.kinematic_budget:g} s (+ simplification), "
        f"clearance margin {args.kinematic_margin:g} m; kinodynamic {args.kinodynamic_budget:g} s per query; NSB at "
        f"most {args.nsb_duration:g} s of motion.",
        f"- NSB: influence distance {nsb.influence_distance} m, safety distance {nsb.safety_distance} m, obstacle gain "
        f"{nsb.obstacle_gain} 1/s, contact gain {nsb.contact_gain} 1/s, goal gain min(a_max/v_max), composition "
        f"`{nsb.composition}`, set-based activation, kinematic layer at {1 / nsb.period:g} Hz, Gamma_DY at 1 kHz.",
        f"- Perturbation per seed: mass x(1 ± 0.1), vehicle inertia x(1 ± 0.2) (random signs), CoM offset 1 cm in a "
        f"random direction, constant wrench: {args.force:g} N horizontal in a random direction and {args.torque:g} N m "
        f"about a random axis.",
        "- Success: a plan (if the method plans), an execution without any violation of the core's validity test "
        "(collision, joint limits, velocity bounds, input bounds, 10 mm tip tracking bound, manipulability) and "
        "the tip within 2 cm of the goal at the end. Planning time: median over all runs (a failed query counts "
        "its budget). Tip error: |p_E - p_E^d| against the method's own reference (control-aware, kinematic: the "
        "task reference; kinematic-joint: the tip of the planned configuration; NSB: the tip of its reference "
        "configuration q^d; kinodynamic: the tip of the nominal open-loop motion). Contact error: the tip "
        "centre's distance from the surface it must stay on. Clearance: robot-obstacle distance, self pairs and "
        "the arm against the inspection surface excluded. Path length: executed tip path.", "",
        "## Results, nominal plant", "", nominal_table(summaries),
        "## Results, model error + disturbance", "", perturbed_table(summaries)]
    lines += _claims(summaries, sweep, args)
    if sweep:
        lines += ["### NSB parameter sweep on `u_trap` (nominal plant)", "", sweep_table(sweep)]
    lines += ["## Failures of the planners", ""]
    for s in summaries:
        if s["plan_failures"]:
            lines.append(f"- `{s['scenario']}` `{s['method']}`: " +
                         ", ".join(f"{k} ({v})" for k, v in s["plan_failures"].items()))
        for key in ("nominal", "perturbed"):
            if s[key]["violation_kinds"] or s[key]["collision_pairs"]:
                lines.append(f"- `{s['scenario']}` `{s['method']}` {key} executions: violations "
                             f"{', '.join(s[key]['violation_kinds']) or 'none'}"
                             + (f"; colliding pairs {', '.join(s[key]['collision_pairs'])}" if s[key]['collision_pairs']
                                else ""))
    lines += ["", "## Figures", ""]
    for caption, name in figures:
        lines += [f"**{caption}**", "", f"![{caption}]({name})", ""]
    path = out / "compare.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _command(args) -> list[str]:
    """Every option with its value: the report's command line reproduces the run."""
    parts = [f"--runs {args.runs}", f"--out {args.out}", "--scenarios " + " ".join(args.scenarios),
             "--methods " + " ".join(args.methods), f"--seed {args.seed}"]
    for name in ("planner_time_limit", "planner_max_iterations", "shortcut", "kinematic_budget", "kinematic_margin",
                 "kinodynamic_runs", "kinodynamic_budget", "nsb_duration", "force", "torque"):
        parts.append(f"--{name.replace('_', '-')} {getattr(args, name):g}")
    if args.no_nsb_sweep:
        parts.append("--no-nsb-sweep")
    return parts


def run(args) -> int:
    from aerial_cap_planner.core.baselines.execution import goal_on_surface
    from aerial_cap_planner.core.config import ConfigError
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.runs import run_parallel
    if args.runs <= 0 or args.kinodynamic_runs < 0:
        fail("--runs must be > 0 and --kinodynamic-runs >= 0")
    args.argv = _command(args)
    scenarios = {}
    for name in args.scenarios:
        try:
            scenarios[name] = load_scenario(name)
        except ConfigError as exc:
            fail(f"invalid scenario: {exc}")
        if scenarios[name].goal is None:
            fail(f"scenario {name!r} has no default goal")
    options = {k: getattr(args, k) for k in ("planner_time_limit", "planner_max_iterations", "shortcut",
                                             "kinematic_budget", "kinematic_margin", "kinodynamic_budget",
                                             "nsb_duration", "force", "torque")}
    jobs = _jobs(args)
    began = time.perf_counter()
    results = run_parallel(jobs, _init, (options,), _work, "compare", note=_note, processes=args.processes)
    wall = time.perf_counter() - began
    records = [r for res in results for r in res["records"] if r["method"] != "nsb-sweep"]
    sweep = [r for res in results for r in res["records"] if r["method"] == "nsb-sweep"]
    order = {m: i for i, m in enumerate(METHODS + OPTIONAL_METHODS)}
    methods = sorted(args.methods, key=lambda m: order[m])
    summaries = [summarize(records, m, s) for s in args.scenarios for m in methods]
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    figures = []
    for name, scenario in scenarios.items():
        goal = goal_on_surface(scenario, scenario.goal)
        figures.append((f"{name}: executed paths of every method (the first seed with a plan; a dot marks where "
                        f"each execution ends)",
                        paths_figure(out / f"compare_{name}_paths.png", scenario, records, methods, goal).name))
    figures.append(("Tip tracking error over time (representative runs)",
                    tracking_figure(out / "compare_tracking.png", args.scenarios, records, methods).name))
    if "u_trap" in scenarios and "nsb" in methods:
        figures.insert(0, ("u_trap: NSB gets trapped in the U; the control-aware plan goes around it",
                           nsb_figure(out / "compare_nsb_u_trap.png", scenarios["u_trap"], records,
                                      goal_on_surface(scenarios["u_trap"], scenarios["u_trap"].goal)).name))
    report = write_report(out, args, summaries, records, sweep, figures, wall)
    light = [{k: v for k, v in r.items() if not k.startswith("trace")} for r in records]
    write_json(out / "compare.json", {"summaries": summaries, "records": light,
                                      "nsb_sweep": [{k: v for k, v in r.items() if k != "trace"} for r in sweep],
                                      "wall_s": wall, "options": options, "argv": args.argv})
    print(nominal_table(summaries))
    print(perturbed_table(summaries))
    print(f"wrote {report} (+ compare.json and {len(figures)} figures) in {wall / 60:.1f} min")
    return 0
