"""The compare command's jobs and what a worker process does with one (runs.run_parallel).

A job is one scenario, one seed and one family of methods (core/baselines/methods.REGISTRY: the kinematic
variants share a plan), or one parameter set of the NSB sweep. A worker plans with each method, executes each
plan on the nominal plant and on the seed's perturbed plant, and returns light records (traces every 0.1 s).
"""
from __future__ import annotations

import time

NSB_SWEEP = ({"influence_distance": 0.25, "safety_distance": 0.05},
             {"influence_distance": 0.35, "safety_distance": 0.1},
             {"influence_distance": 0.5, "safety_distance": 0.1},
             {"influence_distance": 0.8, "safety_distance": 0.2},
             {"influence_distance": 0.35, "safety_distance": 0.1, "obstacle_gain": 10.0},
             {"influence_distance": 0.35, "safety_distance": 0.1, "composition": "nsb"})

_WORKER: dict = {}


def init_worker(options: dict) -> None:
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
        from dataclasses import replace
        scenario = load_scenario(name)
        clearance = _WORKER["options"]["clearance"]
        cache[name] = scenario if clearance is None else replace(scenario, clearance=float(clearance))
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


def work(job: dict) -> dict:
    """One job in a worker: the NSB parameter sweep, or one family of methods planned and executed."""
    began = time.perf_counter()
    records = _sweep(job) if job["kind"] == "nsb-sweep" else _plan_and_execute(job)
    return {"records": records, "job": job, "wall_s": time.perf_counter() - began}


def _plan_and_execute(job: dict) -> list[dict]:
    """Plan with each method of the job (one family: they may share a plan), then execute each plan on the
    nominal plant (unless the job skips it) and on the seed's perturbed plant."""
    from aerial_cap_planner.core.baselines import methods, robustness
    from aerial_cap_planner.core.baselines.execution import goal_on_surface
    opts = _WORKER["options"]
    scenario = _scenario(job["scenario"])
    goal = goal_on_surface(scenario, scenario.goal)
    seed = job["seed"]
    pert = robustness.perturbation(seed, force=opts["force"], torque=opts["torque"])
    shared = {"methods": tuple(job["methods"])}
    records = []
    if opts["kinematic_margin"] is None:        # like with like: the control-aware planner's margin
        opts = {**opts, "kinematic_margin": scenario.clearance}
    for name in job["methods"]:
        method = methods.spec(name).configure(opts, seed)
        planned = method.plan(scenario, scenario.goal, shared)
        nominal = perturbed = None
        if planned.planned:
            if job["nominal"]:
                nominal = method.execute(scenario, planned.plan, robustness.NOMINAL)
            perturbed = method.execute(scenario, planned.plan, pert)
        info = dict(planned.info)
        info.update(method.execution_info(planned, nominal, perturbed))
        records.append(_record(name, scenario, seed, planned.planned, planned.planning_time_s,
                               planned.trajectory_time_s, planned.failure_reason, nominal, perturbed, pert, info,
                               goal))
    return records


def _sweep(job: dict) -> list[dict]:
    """One NSB parameter set of the sweep on the nominal plant."""
    from aerial_cap_planner.core.baselines.execution import goal_on_surface
    from aerial_cap_planner.core.baselines.nsb import NSBConfig, run_nsb
    scenario = _scenario(job["scenario"])
    config = NSBConfig(duration=_WORKER["options"]["nsb_duration"], **job["params"])
    result = run_nsb(scenario, scenario.goal, config)
    goal = goal_on_surface(scenario, scenario.goal)
    return [{"method": "nsb-sweep", "scenario": scenario.name, "params": job["params"], "metrics": result.metrics,
             "outcome": result.info["outcome"], "trace": _trace(result.motion, goal)}]


def note(result: dict) -> str:
    job = result["job"]
    name = job["kind"]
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


def jobs(args) -> list[dict]:
    """One job per scenario, seed and family of methods (methods.REGISTRY); a deterministic method's nominal
    execution only with the first seed."""
    from aerial_cap_planner.core.baselines import methods
    options = vars(args)
    families: dict[str, list[str]] = {}
    for name in args.methods:
        families.setdefault(methods.spec(name).family, []).append(name)
    ordered = sorted(families.values(), key=lambda names: methods.spec(names[0]).job_order)
    jobs = []
    for scenario in args.scenarios:
        for names in ordered:
            entry = methods.spec(names[0])
            cost = entry.cost(scenario, options, len(names))
            jobs += [{"kind": entry.family, "methods": names, "scenario": scenario, "seed": s,
                      "nominal": not entry.deterministic or s == args.seed, "cost": cost}
                     for s in range(args.seed, args.seed + getattr(args, entry.runs))]
    if "nsb" in args.methods and not args.no_nsb_sweep and "u_trap" in args.scenarios:
        jobs += [{"kind": "nsb-sweep", "scenario": "u_trap", "seed": args.seed, "params": p, "cost": 4.0}
                 for p in NSB_SWEEP]
    # longest first: the pool then ends with short jobs on every core
    return sorted(jobs, key=lambda j: -j["cost"])
