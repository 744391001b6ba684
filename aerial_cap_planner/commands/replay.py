"""`aerial-cap replay BAG`: the figures and the 3-D page of a recorded run (`aerial-cap demo --record BAG`) from the
bag alone.

From the rosbag2 MCAP bag (ros/bag.py): the executed streams (end_effector_pose, odom, joint_states,
actuator_commands_stamped), the executed reference (reference_trajectory, stamped with the origin the controller
used) and the plan it came from (planned_trajectory, predicted_path, predicted_base_path and planning_tree with the
plan's stamp). The tracking figure is computed by the demo's own functions (ros/tracking.py) on the same messages:
its arrays (DIR/<name>_tracking.npz) equal the live run's. The scenario is the one the bag names (its custom_data),
unless --scenario / --scenario-file is given.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from aerial_cap_planner.commands.options import fail, write_json

STREAMS = ("end_effector_pose", "odom", "joint_states", "actuator_commands_stamped")
PLAN_TOPICS = ("planned_trajectory", "predicted_path", "predicted_base_path", "planning_tree")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=Path, metavar="BAG", help="a rosbag2 bag directory (MCAP storage)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="output directory (default: the bag's directory name + _replay beside it)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--scenario", default=None, metavar="NAME", help="the run's scenario, if the bag names none")
    group.add_argument("--scenario-file", type=Path, default=None, metavar="PATH", help="the run's scenario file")


class ReplayError(RuntimeError):
    """The bag lacks what a figure needs; str() says what."""


def _stamp(msg) -> float:
    from aerial_cap_planner.ros.conversions import seconds
    if hasattr(msg, "header"):
        return seconds(msg.header.stamp)
    markers = [m for m in msg.markers if m.action != m.DELETEALL]
    return seconds(markers[0].header.stamp) if markers else float("nan")


def read_run(path: Path) -> dict:
    """The bag's messages grouped by topic (without the leading slash), each topic in the order it was written."""
    from aerial_cap_planner.ros.bag import read_bag
    topics: dict[str, list] = {}
    for item in read_bag(path):
        topics.setdefault(item.topic.lstrip("/"), []).append(item)
    for items in topics.values():
        items.sort(key=lambda m: m.sequence)
    return topics


def stream_arrays(topics: dict):
    """tip, odom, joints, commands as ros/tracking.py lays them out (the tip's first column: log time [s])."""
    import numpy as np

    from aerial_cap_planner.ros.conversions import seconds
    tip = [(m.log_time_ns * 1e-9, seconds(m.message.header.stamp), m.message.pose.position.x,
            m.message.pose.position.y, m.message.pose.position.z) for m in topics.get("end_effector_pose", [])]
    odom = []
    for m in topics.get("odom", []):
        p, o = m.message.pose.pose.position, m.message.pose.pose.orientation
        odom.append((seconds(m.message.header.stamp), p.x, p.y, p.z, o.x, o.y, o.z, o.w))
    joints = [(seconds(m.message.header.stamp), *m.message.position) for m in topics.get("joint_states", [])]
    commands = [(seconds(m.message.header.stamp), *m.message.effort)
                for m in topics.get("actuator_commands_stamped", [])]
    return (np.array(tip, dtype=float).reshape(-1, 5), np.array(odom, dtype=float).reshape(-1, 8),
            np.array(joints, dtype=float), np.array(commands, dtype=float))


def executed_plan(topics: dict) -> dict:
    """The last executed reference and the plan's messages carrying its planned origin (the plan's stamp)."""
    references = topics.get("reference_trajectory", [])
    if not references:
        raise ReplayError("no reference_trajectory in the bag (no execution was recorded)")
    reference = references[-1]
    # The plan executed: the last planned_trajectory written before the reference with its tip path.
    from aerial_cap_planner.ros.conversions import trajectory_tip_positions
    import numpy as np
    executed_tip = trajectory_tip_positions(reference.message)
    candidates = [m for m in topics.get("planned_trajectory", []) if m.log_time_ns <= reference.log_time_ns
                  and np.array_equal(trajectory_tip_positions(m.message), executed_tip)]
    if not candidates:
        raise ReplayError("the bag has no planned_trajectory of the executed reference")
    planned = candidates[-1].message
    origin_planned = _stamp(planned)
    out = {"reference": reference.message, "planned_trajectory": planned, "origin": _stamp(reference.message),
           "planned_origin": origin_planned}
    for topic in PLAN_TOPICS[1:]:
        matching = [m.message for m in topics.get(topic, []) if abs(_stamp(m.message) - origin_planned) < 1e-6]
        out[topic] = matching[-1] if matching else None
    if out["predicted_path"] is None:
        raise ReplayError("the bag has no predicted_path of the executed plan (needed for the prediction)")
    return out


def scenario_of(args, path: Path):
    from aerial_cap_planner.core.config import ConfigError
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.ros.bag import bag_custom_data
    custom = bag_custom_data(path)
    try:
        if args.scenario_file is not None:
            return load_scenario(path=args.scenario_file)
        if args.scenario is not None:
            return load_scenario(args.scenario)
        if custom.get("aerial_cap_planner.scenario_file"):
            return load_scenario(path=custom["aerial_cap_planner.scenario_file"])
        if custom.get("aerial_cap_planner.scenario"):
            return load_scenario(custom["aerial_cap_planner.scenario"])
    except (ConfigError, OSError) as exc:
        fail(f"invalid scenario: {exc}")
    fail("the bag names no scenario: give --scenario NAME or --scenario-file PATH")


def run(args) -> int:
    from aerial_cap_planner.commands.demo import write_run_figures
    from aerial_cap_planner.ros.bag import BagError
    from aerial_cap_planner.ros.tracking import NoExecutionData, compare_tip, tracking_series

    bag = Path(args.bag)
    if not bag.exists():
        fail(f"{bag}: no such bag")
    scenario = scenario_of(args, bag)
    out = args.out if args.out is not None else bag.parent / f"{bag.name}_replay"
    try:
        topics = read_run(bag)
        plan = executed_plan(topics)
        tip, odom, joints, commands = stream_arrays(topics)
        comparison = compare_tip(tip, plan["predicted_path"], plan["origin"] - plan["planned_origin"])
    except (BagError, ReplayError, NoExecutionData) as exc:
        fail(f"{bag}: {exc}", status=1)
    name = scenario.name
    series = tracking_series(comparison, plan["origin"], odom, joints, commands, scenario.robot)
    files = write_run_figures(out, name, scenario, series, comparison, plan["planned_trajectory"],
                              plan["predicted_path"], plan["predicted_base_path"], plan["planning_tree"],
                              (f"replayed from {bag.name}", f"the run replayed from the bag {bag.name}"))
    counts = {topic: len(items) for topic, items in sorted(topics.items())}
    summary = {"bag": str(bag), "scenario": name, "messages": counts, "files": files,
               "executed_vs_predicted_tip": {k: comparison[k] for k in ("max_m", "rms_m", "final_m", "samples")}}
    write_json(out / f"{name}_replay.json", summary)
    print(f"replayed {bag}: {sum(counts.values())} messages on {len(counts)} topics; executed vs predicted tip max "
          f"{comparison['max_m'] * 1000:.4f} mm over {comparison['samples']} poses")
    print(f"wrote {', '.join(files.values())}")
    return 0
