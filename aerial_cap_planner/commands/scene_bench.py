"""Measurements of the live planning scene: `python -m aerial_cap_planner.commands.scene_bench`.

core      LiveScene.apply of N box objects in one call; use_scene (the collision checker rebuilt) and the lead's
          grids (prepare_lead), what the planner's search process does when a job brings a new scene
planning  the same scene (a scenario plus N boxes) loaded from YAML or made by apply: the planner's search time
          on the same queries and seeds, each loop prepared as the node's search process prepares it (warm-up, or
          use_scene + prepare_lead)
service   simulator_node and planner_node processes: apply_scene with N objects (round trip through the service
          from this process), get_scene

clouds    the scenario's obstacles (floor excepted) given only as a point cloud of their surfaces (every
          --cloud-spacing m), one OcTree (--cloud-resolution), against its primitives: the search time, same seeds

Boxes: 0.1 m cubes on a grid on the floor beside the scene (y from 0.9 m), in the broad phase's grid like any
bounded obstacle. Prints JSON lines; docs/results/2026-12-22-live-scene.md records the figures.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from dataclasses import replace

import numpy as np


def boxes(n: int) -> list[dict]:
    side = int(np.ceil(np.sqrt(n)))
    out = []
    for k in range(n):
        i, j = divmod(k, side)
        out.append({"name": f"box_{k}", "type": "box", "size": [0.1, 0.1, 0.1],
                    "position": [-3.0 + 6.0 * j / max(side - 1, 1), 0.9 + 0.06 * i, 0.05]})
    return out


def scene_objects(specs):
    from aerial_cap_planner.core.scene.live_scene import Pose, Primitive, SceneObject
    return [SceneObject(s["name"], pose=Pose(tuple(s["position"])), primitives=(Primitive("box", tuple(s["size"])),))
            for s in specs]


def core(name: str, n: int, clearance: float) -> dict:
    from aerial_cap_planner.core.scene.live_scene import LiveScene, use_scene
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    from aerial_cap_planner.core.planning.planner import ControlAwarePlanner
    scenario = replace(load_scenario(name), clearance=clearance)
    loop = ClosedLoop.build(scenario)
    q = loop.start_state().q
    objects = scene_objects(boxes(n))
    scene = LiveScene(scenario)
    began = time.perf_counter()
    snapshot = scene.apply(objects, q)
    applied = time.perf_counter() - began
    began = time.perf_counter()
    use_scene(loop, snapshot)
    used = time.perf_counter() - began
    began = time.perf_counter()
    ControlAwarePlanner(loop).prepare_lead()
    lead = time.perf_counter() - began
    return dict(measure="core", scenario=name, objects=n, apply_s=applied, use_scene_s=used, prepare_lead_s=lead)


def planning(name: str, n: int, clearance: float, seeds: list[int], time_limit: float) -> list[dict]:
    from aerial_cap_planner.core.config import load_yaml
    from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
    from aerial_cap_planner.core.scene.live_scene import LiveScene, use_scene
    from aerial_cap_planner.core.scene.scenario import load_scenario, parse_scenario, scenario_path
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    path = scenario_path(name)
    data = load_yaml(path)
    specs = boxes(n)
    data["obstacles"] = list(data["obstacles"]) + specs
    from_yaml = ClosedLoop.build(replace(parse_scenario(data, path), clearance=clearance))
    ControlAwarePlanner(from_yaml).warm_up(from_yaml.start_state())
    applied = ClosedLoop.build(replace(load_scenario(name), clearance=clearance))
    start = applied.start_state()
    ControlAwarePlanner(applied).warm_up(start)
    snapshot = LiveScene(applied.scenario).apply(scene_objects(specs), start.q)
    use_scene(applied, snapshot)
    ControlAwarePlanner(applied).prepare_lead()
    assert [o.name for o in applied.scenario.obstacles] == [o.name for o in from_yaml.scenario.obstacles]
    goal = np.asarray(applied.scenario.goal, dtype=float)
    rows = []
    for seed in seeds:
        for label, loop in (("yaml", from_yaml), ("apply_scene", applied)):
            plan = ControlAwarePlanner(loop, PlannerConfig(time_limit=time_limit, seed=seed)).solve(start, goal)
            rows.append(dict(measure="planning", scenario=name, objects=n, scene=label, seed=seed,
                             success=plan.success, planning_time_s=plan.stats.planning_time_s,
                             iterations=plan.stats.iterations))
            print(json.dumps(rows[-1]), flush=True)
    return rows


def surface_points(obstacle, spacing: float) -> np.ndarray:
    """Points every `spacing` m on the surface of a box or a cylinder (world): what a sensor around it would see."""
    def grid(a: float, b: float) -> np.ndarray:
        u = np.arange(-a / 2, a / 2 + 1e-9, spacing)
        v = np.arange(-b / 2, b / 2 + 1e-9, spacing)
        return np.stack(np.meshgrid(u, v, indexing="ij"), axis=-1).reshape(-1, 2)
    local = []
    if obstacle.kind == "box":
        size = np.asarray(obstacle.size, dtype=float)
        for axis in range(3):
            others = [k for k in range(3) if k != axis]
            uv = grid(size[others[0]], size[others[1]])
            for sign in (-1.0, 1.0):
                face = np.zeros((len(uv), 3))
                face[:, others] = uv
                face[:, axis] = sign * size[axis] / 2
                local.append(face)
    elif obstacle.kind == "cylinder":
        radius, length = obstacle.size
        angles = np.arange(0.0, 2 * np.pi, spacing / radius)
        z = np.arange(-length / 2, length / 2 + 1e-9, spacing)
        a, zz = np.meshgrid(angles, z, indexing="ij")
        local.append(np.stack([radius * np.cos(a).ravel(), radius * np.sin(a).ravel(), zz.ravel()], axis=1))
        r = np.arange(0.0, radius + 1e-9, spacing)
        for sign in (-1.0, 1.0):
            rr, aa = np.meshgrid(r, angles, indexing="ij")
            local.append(np.stack([(rr * np.cos(aa)).ravel(), (rr * np.sin(aa)).ravel(),
                                   np.full(rr.size, sign * length / 2)], axis=1))
    else:
        raise ValueError(f"no surface sampling for a {obstacle.kind}")
    points = np.concatenate(local)
    return points @ obstacle.placement.rotation.T + obstacle.placement.translation


def clouds(name: str, spacing: float, resolution: float, seeds: list[int], time_limit: float,
           clearance: float | None) -> list[dict]:
    """The scenario's obstacles (floor and inspection surface excepted) given only as a point cloud of their
    surfaces, voxelized into one OcTree, against the primitives: the planner's search time on the same seeds."""
    from aerial_cap_planner.core.planning.planner import ControlAwarePlanner, PlannerConfig
    from aerial_cap_planner.core.scene.live_scene import LiveScene, Operation, SceneObject, use_scene
    from aerial_cap_planner.core.scene.point_cloud import CloudConfig, cloud_voxels
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.core.simulation.closed_loop import ClosedLoop
    scenario = load_scenario(name)
    if clearance is not None:
        scenario = replace(scenario, clearance=clearance)
    primitive = ClosedLoop.build(scenario)
    start = primitive.start_state()
    ControlAwarePlanner(primitive).warm_up(start)
    sensed = [o for o in scenario.obstacles if not o.inspection and o.kind != "plane"]
    began = time.perf_counter()
    points = np.concatenate([surface_points(o, spacing) for o in sensed])
    config = CloudConfig(resolution=resolution, max_range=0.0, padding=0.03, max_points=max(len(points), 1))
    voxels, report = cloud_voxels(points, start.q[:3], start.q, config, None)
    voxel_s = time.perf_counter() - began
    cloud = ClosedLoop.build(scenario)
    changes = [SceneObject(o.name, Operation.REMOVE) for o in sensed] + [SceneObject("point_cloud", voxels=voxels)]
    began = time.perf_counter()
    use_scene(cloud, LiveScene(scenario).apply(changes, start.q))
    ControlAwarePlanner(cloud).prepare_lead()
    prepare_s = time.perf_counter() - began
    print(json.dumps(dict(measure="cloud_scene", scenario=name, points=len(points), voxels=len(voxels),
                          resolution=resolution, voxelize_s=voxel_s, use_scene_and_lead_s=prepare_s,
                          report=str(report))), flush=True)
    goal = np.asarray(scenario.goal, dtype=float)
    rows = []
    for seed in seeds:
        for label, loop in (("primitives", primitive), ("point_cloud", cloud)):
            plan = ControlAwarePlanner(loop, PlannerConfig(time_limit=time_limit, seed=seed)).solve(start, goal)
            rows.append(dict(measure="cloud_planning", scenario=name, scene=label, seed=seed, success=plan.success,
                             planning_time_s=plan.stats.planning_time_s, iterations=plan.stats.iterations,
                             min_clearance_m=plan.stats.min_clearance_m, load_average=os.getloadavg()[0]))
            print(json.dumps(rows[-1]), flush=True)
    return rows


def service(n: int, repeats: int, log_dir: str) -> list[dict]:
    """simulator_node and planner_node as processes (ros/launcher.py), the client in this one."""
    import rclpy
    from aerial_cap_interfaces.srv import ApplyScene, GetScene
    from pathlib import Path

    from aerial_cap_planner.core.scene.live_scene import LiveScene
    from aerial_cap_planner.core.scene.scenario import load_scenario
    from aerial_cap_planner.ros.conversions.live_scene import collision_object_msg
    from aerial_cap_planner.ros.launcher import NodeLauncher, ros_environment
    ros_environment()
    Path(log_dir).mkdir(parents=True, exist_ok=True)
    launcher = NodeLauncher(Path(log_dir))
    rows = []
    try:
        launcher.start("simulator_node")
        launcher.start("planner_node")
        rclpy.init()
        node = rclpy.create_node("scene_bench")
        apply_client = node.create_client(ApplyScene, "apply_scene")
        get_client = node.create_client(GetScene, "get_scene")
        if not apply_client.wait_for_service(timeout_sec=120.0):
            raise RuntimeError(f"no apply_scene service\n{launcher.logs()}")
        entries = LiveScene(load_scenario("pipe")).apply(scene_objects(boxes(n))).entries[-n:]
        msgs = [collision_object_msg(e) for e in entries]

        def call(client, request):
            began = time.perf_counter()
            future = client.call_async(request)
            rclpy.spin_until_future_complete(node, future, timeout_sec=120.0)
            return future.result(), time.perf_counter() - began
        for k in range(repeats):
            # ADD of n objects (replacing the same ids after the first call: the same work each time)
            response, elapsed = call(apply_client, ApplyScene.Request(objects=msgs))
            scene, got = call(get_client, GetScene.Request())
            rows.append(dict(measure="service", objects=n, apply_round_trip_s=elapsed, code=response.error_code.val,
                             version=response.version, get_scene_round_trip_s=got,
                             scene_objects=len(scene.scene.objects), load_average=os.getloadavg()[0]))
            print(json.dumps(rows[-1]), flush=True)
        node.destroy_node()
    finally:
        launcher.stop_all()
        rclpy.try_shutdown()
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--objects", type=int, default=1000)
    parser.add_argument("--scenario", default="pipe")
    parser.add_argument("--clearance", type=float, default=0.0)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--log-dir", default="out/scene_bench")
    parser.add_argument("--cloud-spacing", type=float, default=0.02)
    parser.add_argument("--cloud-resolution", type=float, default=0.02)
    parser.add_argument("--only", choices=("core", "planning", "service", "clouds"), nargs="+",
                        default=["core", "planning", "service"])
    args = parser.parse_args(argv)
    print(json.dumps(dict(load_average=os.getloadavg())), flush=True)
    if "core" in args.only:
        print(json.dumps(core(args.scenario, args.objects, args.clearance)), flush=True)
    if "planning" in args.only:
        rows = planning(args.scenario, args.objects, args.clearance, args.seeds, args.time_limit)
        for label in ("yaml", "apply_scene"):
            times = [r["planning_time_s"] for r in rows if r["scene"] == label]
            print(json.dumps(dict(measure="planning_median", scene=label, median_s=statistics.median(times))))
    if "clouds" in args.only:
        rows = clouds(args.scenario, args.cloud_spacing, args.cloud_resolution, args.seeds, args.time_limit, None)
        for label in ("primitives", "point_cloud"):
            done = [r for r in rows if r["scene"] == label]
            print(json.dumps(dict(measure="cloud_planning_median", scene=label,
                                  successes=sum(r["success"] for r in done), runs=len(done),
                                  median_s=statistics.median(r["planning_time_s"] for r in done))))
    if "service" in args.only:
        rows = service(args.objects, args.repeats, args.log_dir)
        print(json.dumps(dict(measure="service_median", objects=args.objects,
                              apply_round_trip_s=statistics.median(r["apply_round_trip_s"] for r in rows),
                              get_scene_round_trip_s=statistics.median(r["get_scene_round_trip_s"] for r in rows))))
    print(json.dumps(dict(load_average=os.getloadavg())), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
