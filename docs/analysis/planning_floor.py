"""Planning against the simulate-once floor, per seed (results/2026-12-22-planning-floor.md).

`cpu`: the scaling benchmark's query (commands/scaling.py: one planning query, the shortcut, the re-execution from the
plan's 10 ms samples), with the wall and the process CPU time of the planning (record_min_clearance, which runs after
the planning clock stops, taken out) and of the re-execution, and a digest of the tree (vertices, parents) and of the
plan's simulated configurations, to compare two clones run by run:

    PYTHONPATH=<clone> .venv/bin/python docs/analysis/planning_floor.py cpu pipe 0 20 out.json [--rejection-memo off]
        [--extension 2.0]

`simulated`: the simulated seconds of every closed-loop simulation of a query (extensions, goal holds, settling) over
the planned trajectory's duration, and the share of the reference samples made that were simulated:

    PYTHONPATH=<clone> .venv/bin/python docs/analysis/planning_floor.py simulated pipe 0 20
"""
import argparse
import hashlib
import json
import statistics
import time
from dataclasses import replace

from ompl import util as ou

from aerial_cap_planner.commands import scaling
from aerial_cap_planner.core.plan.verification import replay_from_file_samples
from aerial_cap_planner.core.planning import planner as P
from aerial_cap_planner.core.planning.ompl_planner import simple_setup
from aerial_cap_planner.core.planning.shortcut import ShortcutConfig, shortcut
from aerial_cap_planner.core.simulation import simulator as S
from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop


def _scene(name: str, config: P.PlannerConfig):
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    scaling._init(config, 30, None, None, None)
    scenario, _ = scaling._scene(("name", name), 0)
    loop = ClosedLoop.build(scenario)
    start = loop.start_state()
    P.ControlAwarePlanner(loop, config).warm_up(start)
    return scenario, loop, start


def cpu(args, config: P.PlannerConfig) -> None:
    """Per seed: planning wall and CPU time, the floor's, their ratios, the digest; a JSON list in args.out."""
    clearance_cpu = [0.0]
    record = P.record_min_clearance

    def timed(*a):
        t = time.process_time()
        record(*a)
        clearance_cpu[0] += time.process_time() - t

    P.record_min_clearance = timed
    scenario, loop, start = _scene(args.scene, config)
    rows = []
    for seed in range(args.seed, args.seed + args.runs):
        setup, ompl_planner = simple_setup(loop, start, scenario.goal, replace(config, seed=seed))
        clearance_cpu[0] = 0.0
        c0 = time.process_time()
        setup.solve(config.time_limit + 1.0)
        planning_cpu = time.process_time() - c0 - clearance_cpu[0]
        plan = ompl_planner.last_plan
        stats = plan.stats
        digest = hashlib.sha1(plan.tree_vertices.tobytes() + plan.tree_parents.tobytes()
                              + (plan.motion.q.tobytes() if plan.success else b"")).hexdigest()[:12]
        row = {"seed": seed, "success": plan.success, "iterations": stats.iterations, "wall_s": stats.planning_time_s,
               "cpu_s": planning_cpu, "rejections": stats.rejections, "digest": digest}
        if plan.success:
            row["T"] = stats.trajectory_time_s
            final = shortcut(P.ControlAwarePlanner(loop, replace(config, seed=seed)), plan,
                             ShortcutConfig(attempts=30, seed=seed))
            w0, c0 = time.perf_counter(), time.process_time()
            replayed = replay_from_file_samples(loop, final)
            row["floor_wall_s"], row["floor_cpu_s"] = time.perf_counter() - w0, time.process_time() - c0
            row["T_final"] = final.stats.trajectory_time_s
            row["deviation_m"], row["valid"] = replayed["max_tip_deviation_m"], replayed["valid"]
            row["ratio_wall"] = (row["wall_s"] / row["T"]) / (row["floor_wall_s"] / row["T_final"])
            row["ratio_cpu"] = (row["cpu_s"] / row["T"]) / (row["floor_cpu_s"] / row["T_final"])
        rows.append(row)
        print(json.dumps(row), flush=True)
    with open(args.out, "w") as f:
        json.dump(rows, f)


def simulated(args, config: P.PlannerConfig) -> None:
    """Simulated over planned seconds (median, min, max) and the share of the reference samples simulated."""
    scenario, loop, start = _scene(args.scene, config)
    steps = {"reference": 0, "simulated": 0}
    run = S.ClosedLoopSimulator.run

    def counted(self, state, reference):
        motion = run(self, state, reference)
        steps["reference"] += reference.y.shape[0] - 1
        steps["simulated"] += motion.steps
        return motion

    S.ClosedLoopSimulator.run = counted
    ratios, made, used = [], 0, 0
    for seed in range(args.seed, args.seed + args.runs):
        steps["reference"] = steps["simulated"] = 0
        setup, ompl_planner = simple_setup(loop, start, scenario.goal, replace(config, seed=seed))
        setup.solve(config.time_limit + 1.0)
        plan = ompl_planner.last_plan
        made, used = made + steps["reference"], used + steps["simulated"]
        if plan.success:
            ratios.append(steps["simulated"] * loop.simulator.config.dt / plan.stats.trajectory_time_s)
    print(f"{args.scene}: simulated / planned trajectory time, median {statistics.median(ratios):.1f} "
          f"(min {min(ratios):.1f}, max {max(ratios):.1f}); simulated {used} of {made} reference steps made "
          f"({100 * used / made:.0f} %)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("cpu", "simulated"))
    parser.add_argument("scene")
    parser.add_argument("seed", type=int)
    parser.add_argument("runs", type=int)
    parser.add_argument("out", nargs="?", help="cpu: the JSON file of the runs")
    parser.add_argument("--rejection-memo", choices=("on", "off"), default="on")
    parser.add_argument("--extension", type=float, default=None, help="PlannerConfig.max_extension_time [s]")
    args = parser.parse_args()
    config = replace(P.PlannerConfig(), rejection_memo=args.rejection_memo)
    if args.extension is not None:
        config = replace(config, max_extension_time=args.extension)
    if args.what == "cpu":
        if args.out is None:
            parser.error("cpu: give the output file")
        cpu(args, config)
    else:
        simulated(args, config)


if __name__ == "__main__":
    main()
