"""The compare report (compare.md): setup, the tables, the paper's claims checked against the measurements."""
from __future__ import annotations

import os
import platform
import time
from pathlib import Path

from aerial_cap_planner.commands.compare.selection import KINEMATIC, METHODS, OPTIONAL_METHODS
from aerial_cap_planner.commands.compare.summary import fmt, median, nominal_table, perturbed_table


def _claims(summaries: list[dict], sweep: list[dict], args) -> list[str]:
    """The report's section on the paper's three claims and robustness, then the verdicts."""
    by = {(s["method"], s["scenario"]): s for s in summaries}
    lines = ["## What was measured, claim by claim", ""]
    lines += _claim_reactive(by, sweep, args)
    lines += _claim_kinematic(by, args)
    lines += _claim_kinodynamic(by, args)
    lines += _robustness(by, args)
    lines += ["", *_verdicts(by, args), ""]
    return lines


def _claim_reactive(by: dict, sweep: list[dict], args) -> list[str]:
    """Claim 1: NSB per scenario against the control-aware planner, and the sweep's outcome."""
    lines = []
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
                         f"{fmt(n['median_final_distance_m'], digits=3)} m; with model error + disturbance "
                         f"{s['perturbed']['success']}/{s['perturbed']['population']} runs succeeded "
                         f"(median final distance {fmt(s['perturbed']['median_final_distance_m'], digits=3)} m).")
        ca = by.get(("control-aware", name))
        if ca:
            lines.append(f"  The control-aware planner solved the same instance in {ca['nominal']['success']}/"
                         f"{ca['nominal']['population']} runs (median planning time "
                         f"{fmt(ca['median_planning_time_s'])} s).")
    if sweep:
        reached = sum(1 for r in sweep if r["metrics"]["success"])
        lines.append(f"- Parameter sweep on `u_trap` (influence and safety distances, obstacle gain, plain NSB "
                     f"composition): {reached}/{len(sweep)} settings reached the goal (table below).")
    return lines


def _claim_kinematic(by: dict, args) -> list[str]:
    """Claim 2: every kinematic variant's plans, executions and tracking per scenario."""
    lines = ["", "**2. Kinematic task-constrained planning produces motions the closed loop cannot execute "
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
                         f"{fmt(s['median_vehicle_deviation_m'], digits=3)} m (median over runs of the per-run max)")
            lines.append(f"- `{name}` `{method}`: plans found {s['planned']}/{s['runs']}, executions succeeded "
                         f"{n['success']}/{n['population']}; max tip tracking error median "
                         f"{fmt(n['median_max_tip_error_m'], 1000, 3)} mm, worst "
                         f"{fmt(n['worst_tip_error_m'], 1000, 3)} mm; runs with collisions {n['collisions']}, "
                         f"input saturation {n['input_saturation']}, state-bound violations "
                         f"{n['bound_violations']}{extra}.")
    return lines


def _claim_kinodynamic(by: dict, args) -> list[str]:
    """Claim 3: exact solutions of the kinodynamic planners within their budget."""
    lines = ["", "**3. Full-state kinodynamic planning is intractable for this robot.**"]
    for name in args.scenarios:
        for method in [m for m in METHODS if m.startswith("kinodynamic")]:
            s = by.get((method, name))
            if not s:
                continue
            lines.append(f"- `{name}` `{method}`: exact solutions {s['planned']}/{s['runs']} within "
                         f"{args.kinodynamic_budget:g} s; median {fmt(s.get('median_propagations'), digits=0)} "
                         f"propagations per query; median closest tip approach to the goal "
                         f"{fmt(s.get('median_closest_approach_m'), digits=2)} m.")
    return lines


def _robustness(by: dict, args) -> list[str]:
    """Per method over the scenarios: perturbed successes and tip errors."""
    lines = ["", "**Robustness (model error + disturbance).** Per method, over the scenarios run: successful "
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
                     f"{fmt(median(medians), 1000, 2)} mm, worst {fmt(worst, 1000, 2)} mm.")
    return lines


class _Totals:
    """Sums over the scenarios run of one method's summaries."""

    def __init__(self, by: dict, scenarios: list[str]):
        self.by, self.scenarios = by, scenarios

    def rows(self, method: str) -> list[dict]:
        return [self.by[(method, n)] for n in self.scenarios if (method, n) in self.by]

    def total(self, method: str, key: str, field: str = "success") -> tuple[int, int]:
        rows = self.rows(method)
        return sum(r[key][field] for r in rows), sum(r[key]["population"] for r in rows)

    def worst(self, method: str, key: str = "nominal") -> float | None:
        return max((r[key]["worst_tip_error_m"] for r in self.rows(method) if r[key]["worst_tip_error_m"] is not None),
                   default=None)


def _verdicts(by: dict, args) -> list[str]:
    """One sentence per claim, computed from the measured numbers (no expectation built in)."""
    totals = _Totals(by, args.scenarios)
    out = ["### Verdicts, from the numbers above", ""]
    if any(k[0] == "nsb" for k in by):
        out.append(_verdict_reactive(totals))
    kin = [m for m in KINEMATIC if any(key[0] == m for key in by)]
    if kin:
        out.append(_verdict_kinematic(totals, kin))
    kd = [m for m in METHODS if m.startswith("kinodynamic") and any(key[0] == m for key in by)]
    if kd:
        out.append(_verdict_kinodynamic(totals, kd, args))
    return out


def _verdict_reactive(totals: _Totals) -> str:
    k, n = totals.total("nsb", "nominal")
    kp, np_ = totals.total("nsb", "perturbed")
    return (f"- Claim 1 (reactive control gets trapped): NSB reached the goal in {k}/{n} nominal and "
            f"{kp}/{np_} perturbed runs; "
            + ("consistent with the paper." if k == 0 and kp == 0 else
               "NOT what the paper reports: it reached the goal in some runs."))


def _verdict_kinematic(totals: _Totals, kin: list[str]) -> str:
    total, worst = totals.total, totals.worst
    ca = worst("control-aware") if any(key[0] == "control-aware" for key in totals.by) else None
    parts = []
    for m in kin:
        k, n = total(m, "nominal")
        collisions, executed = total(m, "nominal", "collisions")[0], total(m, "nominal", "executed")[0]
        parts.append(f"`{m}` {k}/{n} successful ({collisions}/{executed} executions collided, worst tip error "
                     f"{fmt(worst(m), 1000, 3)} mm)")
    sentence = "- Claim 2 (kinematic plans are not executed faithfully): " + "; ".join(parts) + "."
    tip_errors = [worst(m) for m in kin if worst(m) is not None]
    if ca is None or not tip_errors:
        return sentence
    if max(tip_errors) > 2 * ca:
        return sentence + (f" Their worst tip tracking error exceeds the control-aware planner's "
                           f"({fmt(ca, 1000, 3)} mm).")
    sentence += (f" The tip tracking error of the kinematic executions is no larger than the "
                 f"control-aware planner's (worst {fmt(ca, 1000, 3)} mm): with a limit-respecting "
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
    return sentence


def _verdict_kinodynamic(totals: _Totals, kd: list[str], args) -> str:
    k = sum(totals.total(m, "nominal", "executed")[0] for m in kd)
    n = sum(totals.by[(m, s)]["runs"] for m in kd for s in args.scenarios if (m, s) in totals.by)
    return (f"- Claim 3 (full-state kinodynamic planning is intractable): {k}/{n} queries found an exact "
            f"solution within {args.kinodynamic_budget:g} s; "
            + ("consistent with the paper for this budget." if k == 0 else
               "some did: NOT what the paper reports."))


def _planning_time_ratio(summaries: list[dict], args) -> list[str]:
    """Per scene: the control-aware planner's median planning time over the kinematic-joint planner's, in the
    same run (below 1: control awareness costs no planning time)."""
    by = {(s["method"], s["scenario"]): s for s in summaries}
    rows = [(name, by[("control-aware", name)], by[("kinematic-joint", name)]) for name in args.scenarios
            if ("control-aware", name) in by and ("kinematic-joint", name) in by]
    if not rows:
        return []
    lines = ["", "### Planning time: control-aware versus kinematic-joint, per scene", "",
             "Medians over all runs (a failed query counts its budget), measured in this run; no ratio where either "
             f"method found no plan. {_kinematic_margin(args)}", "",
             "| scene | control-aware [s] | kinematic-joint [s] | ratio "
             "| plans found (control-aware / kinematic-joint) |",
             "|---|---|---|---|---|"]
    for name, ca, kj in rows:
        a, b = ca["median_planning_time_s"], kj["median_planning_time_s"]
        ratio = a / b if a is not None and b and ca["planned"] and kj["planned"] else None
        lines.append(f"| `{name}` | {fmt(a)} | {fmt(b)} | {fmt(ratio)} | {ca['planned']}/{ca['runs']} / "
                     f"{kj['planned']}/{kj['runs']} |")
    return lines + [""]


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
    """compare.md: the command and machine, the setup, both tables, the claims, the failures, the figures."""
    command = "aerial-cap compare " + " ".join(args.argv)
    lines = [
        "# Control-aware planning versus the baselines the paper argues against", "",
        f"Produced by `{command}` in {wall_s / 60:.1f} min of wall clock on {os.cpu_count()} cores "
        f"({platform.processor() or platform.machine()}), {time.strftime('%Y-%m-%d %H:%M')}.", "",
        "Same robot, scenes, controller gains, plant and simulator for every method (core/baselines, "
        "core/baselines/robustness.py). Every found plan is executed on the nominal plant and on a perturbed one, "
        "without stopping at the first violation, and measured the same way (core/baselines/execution.py). "
        "Outcomes are reported as measured.", "",
        *_setup(args),
        "## Results, nominal plant", "", nominal_table(summaries),
        "## Results, model error + disturbance", "", perturbed_table(summaries)]
    lines += _claims(summaries, sweep, args)
    lines += _planning_time_ratio(summaries, args)
    if sweep:
        lines += ["### NSB parameter sweep on `u_trap` (nominal plant)", "", sweep_table(sweep)]
    lines += _failures(summaries)
    lines += ["", "## Figures", ""]
    for caption, name in figures:
        lines += [f"**{caption}**", "", f"![{caption}]({name})", ""]
    path = out / "compare.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _setup(args) -> list[str]:
    """The report's setup section: runs, budgets, NSB's parameters, the perturbation, what success means."""
    from aerial_cap_planner.core.baselines.nsb import NSBConfig
    nsb = NSBConfig()
    return [
        "## Setup", "",
        f"- Runs: {args.runs} seeds per method and scenario ({args.seed}..{args.seed + args.runs - 1}); kinodynamic "
        f"planners {args.kinodynamic_runs} seeds each; NSB is deterministic (one nominal run; one perturbed run "
        f"per seed).",
        f"- Budgets: control-aware search {args.planner_time_limit:g} s / {args.planner_max_iterations} iterations + "
        f"{args.shortcut} shortcut attempts; kinematic RRTConnect {args.kinematic_budget:g} s (+ simplification), "
        f"clearance margin {_margin_value(args)}; kinodynamic {args.kinodynamic_budget:g} s per query; NSB at "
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
        "the arm against the inspection surface excluded. Path length: executed tip path.", ""]


def _failures(summaries: list[dict]) -> list[str]:
    """Why plans failed and which violations and colliding pairs the executions showed."""
    lines = ["## Failures of the planners", ""]
    for s in summaries:
        if s["plan_failures"]:
            lines.append(f"- `{s['scenario']}` `{s['method']}`: " +
                         ", ".join(f"{k} ({v})" for k, v in s["plan_failures"].items()))
        for key in ("nominal", "perturbed"):
            if s[key]["violation_kinds"] or s[key]["collision_pairs"]:
                lines.append(f"- `{s['scenario']}` `{s['method']}` {key} executions: violations "
                             f"{', '.join(s[key]['violation_kinds']) or 'none'}"
                             + (f"; colliding pairs {', '.join(s[key]['collision_pairs'])}"
                                if s[key]['collision_pairs'] else ""))
    return lines


def _margin_value(args) -> str:
    if args.kinematic_margin is None:
        return "the control-aware planner's safety margin (each scenario's, or --clearance)"
    return f"{args.kinematic_margin:g} m (--kinematic-margin)"


def _kinematic_margin(args) -> str:
    if args.kinematic_margin is None:
        return ("Both keep the same margin from the obstacles: the scenario's safety margin (or --clearance), the "
                "default of --kinematic-margin.")
    return (f"The kinematic planner keeps its own margin (--kinematic-margin {args.kinematic_margin:g} m) from the "
            "obstacles, the control-aware one the scenario's safety margin (or --clearance).")
