"""Per method and scenario summaries of the compare records, and the two result tables of the report."""
from __future__ import annotations

import math


def median(values):
    import numpy as np
    values = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.median(values)) if values else None


def summarize(records: list[dict], method: str, scenario: str) -> dict:
    rows = [r for r in records if r["method"] == method and r["scenario"] == scenario]
    rows.sort(key=lambda r: r["seed"])
    out = {"method": method, "scenario": scenario, "runs": len(rows), "planned": sum(r["planned"] for r in rows)}
    planned = [r for r in rows if r["planned"]]
    out["median_planning_time_s"] = median([r["planning_time_s"] for r in rows])
    out["median_trajectory_time_s"] = median([r["trajectory_time_s"] for r in planned])
    for key in ("nominal", "perturbed"):
        executed = [r[key] for r in planned if r[key] is not None]
        # a failed plan counts as a failure; NSB's nominal run is one (deterministic)
        population = len(executed) if method == "nsb" and key == "nominal" else len(rows)
        s = {"executed": len(executed), "population": population,
             "success": sum(m["success"] for m in executed),
             "reached": sum(m["reached"] for m in executed),
             "median_max_tip_error_m": median([m["max_tip_error_m"] for m in executed]),
             "worst_tip_error_m": max((m["max_tip_error_m"] for m in executed if m["max_tip_error_m"] is not None),
                                      default=None),
             "worst_contact_error_m": max((m["max_contact_error_m"] for m in executed), default=None),
             "collisions": sum(m["collision"] for m in executed),
             "input_saturation": sum(m["input_saturation"] for m in executed),
             "bound_violations": sum(m["bound_violation"] for m in executed),
             "other_violations": sum(1 for m in executed
                                     if m["violation_kind"] in ("tracking_error", "manipulability")),
             "min_clearance_m": min((m["min_clearance_m"] for m in executed), default=None),
             "median_path_length_m": median([m["path_length_m"] for m in executed]),
             "median_final_distance_m": median([m["final_tip_distance_m"] for m in executed]),
             "violation_kinds": sorted({m["violation_kind"] for m in executed if m["violation_kind"]}),
             "collision_pairs": sorted({p for m in executed for p in m["collision_pairs"]})}
        out[key] = s
    deviations = [r["info"].get("max_vehicle_deviation_m") for r in planned if r["info"].get("max_vehicle_deviation_m")
                  is not None]
    if deviations:
        out["median_vehicle_deviation_m"] = median(deviations)
    failures = {}
    for r in rows:
        if not r["planned"]:
            key = (r["failure_reason"] or "no plan").split(",")[0].split(" (")[0]
            failures[key] = failures.get(key, 0) + 1
    out["plan_failures"] = failures
    if method.startswith("kinodynamic"):
        out["median_propagations"] = median([r["info"].get("propagations") for r in rows])
        out["median_closest_approach_m"] = median([r["info"].get("closest_goal_distance_m") for r in rows])
    return out


def fmt(value, scale=1.0, digits=2, dash="—"):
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
            f"| {fmt(s['median_planning_time_s']) if s['method'] != 'nsb' else '— (reactive)'} "
            f"| {fmt(s['median_trajectory_time_s'], digits=1)} | {fmt(n['median_path_length_m'])} "
            f"| {fmt(n['median_max_tip_error_m'], 1000, 3)} / {fmt(n['worst_tip_error_m'], 1000, 3)} "
            f"| {fmt(n['worst_contact_error_m'], 1000, 2)} | {_rate(n['collisions'], n['executed'])} "
            f"| {_rate(n['input_saturation'], n['executed'])} | {_rate(n['bound_violations'], n['executed'])} "
            f"| {fmt(n['min_clearance_m'], digits=3)} |")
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
            f"| {fmt(p['median_max_tip_error_m'], 1000, 3)} / {fmt(p['worst_tip_error_m'], 1000, 3)} "
            f"| {fmt(p['worst_contact_error_m'], 1000, 2)} | {_rate(p['collisions'], p['executed'])} "
            f"| {_rate(p['input_saturation'], p['executed'])} | {_rate(p['bound_violations'], p['executed'])} "
            f"| {fmt(p['min_clearance_m'], digits=3)} | {fmt(p['median_final_distance_m'], digits=3)} |")
    return "\n".join(lines) + "\n"
