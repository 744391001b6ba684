"""`aerial-cap load-test`: the demo (or any command) run N times while the machine is loaded on purpose.

The load: `--busy K` CPU-bound processes (a Python loop each) and `--burst`, a process that
compiles as `make install` does, over and over: numba compiling every kernel into a fresh cache directory
(`aerial-cap warm-up` with its own NUMBA_CACHE_DIR), then byte-compiling the installed packages. Each run gets a
ROS domain of its own. Prints one line per run and a summary; writes DIR/load_test.json.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import shlex
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

BUSY_LOOP = "while True:\n    pass\n"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=10, help="how many times the command runs (default 10)")
    parser.add_argument("--busy", type=int, default=2, help="CPU-bound processes alongside (default 2)")
    parser.add_argument("--burst", choices=("on", "off"), default="on",
                        help="on: a process that compiles (numba into a fresh cache, then compileall), "
                             "repeatedly, alongside (default on)")
    parser.add_argument("--command", default=None,
                        help="the command to run, split like a shell would (default: aerial-cap demo "
                             "--scenario pipe --out DIR/run_K)")
    parser.add_argument("--out", type=Path, default=Path("out/load_test"), help="output directory")


def _demo_command(out: Path, k: int) -> list[str]:
    return [sys.executable, "-m", "aerial_cap_planner.cli", "demo", "--scenario", "pipe",
            "--out", str(out / f"run_{k}")]


def _start_load(busy: int, burst: bool, scratch: Path) -> list[subprocess.Popen]:
    procs = [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(busy)]
    if burst:
        site = sysconfig.get_paths()["purelib"]
        script = (f"while true; do NUMBA_CACHE_DIR={shlex.quote(str(scratch))}/numba_$RANDOM "
                  f"{shlex.quote(sys.executable)} -m aerial_cap_planner.cli warm-up >/dev/null 2>&1; "
                  f"{shlex.quote(sys.executable)} -m compileall -f -q {shlex.quote(site)} >/dev/null 2>&1; "
                  f"rm -rf {shlex.quote(str(scratch))}/numba_*; done")
        procs.append(subprocess.Popen(["bash", "-c", script], start_new_session=True))
    return procs


def _stop_load(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        try:
            if p.args and p.args[0] == "bash":
                os.killpg(p.pid, 15)
            else:
                p.terminate()
        except ProcessLookupError:
            pass
    for p in procs:
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()


def _demo_figures(run_dir: Path) -> dict:
    """What the demo's report says of a run (executed vs predicted tip, planning time, real-time factor)."""
    reports = sorted(run_dir.glob("demo_*.json"))
    if not reports:
        return {}
    report = json.loads(reports[0].read_text())
    execution = report.get("execution", {})
    tip = execution.get("executed_vs_predicted_tip", {})
    return {"success": report.get("success"), "failure": report.get("failure"),
            "planning_time_s": report.get("planning", {}).get("planning_time_s"),
            "executed_vs_predicted_max_m": tip.get("max_m"),
            "real_time_factor": (execution.get("simulator_real_time_factor") or {}).get("overall"),
            "node_exit_status": report.get("node_exit_status"), "wall_time_s": report.get("wall_time_s")}


def _load_average() -> float:
    return os.getloadavg()[0]


def run(args) -> int:
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    with tempfile.TemporaryDirectory(prefix="aerial_cap_load_") as scratch:
        load = _start_load(args.busy, args.burst == "on", Path(scratch))
        try:
            print(f"load: {args.busy} CPU-bound process(es), burst {args.burst}; {args.runs} runs", flush=True)
            for k in range(args.runs):
                command = shlex.split(args.command) if args.command else _demo_command(out, k)
                env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                           ROS_DOMAIN_ID=str(random.randint(101, 200)))
                began = time.perf_counter()
                log = out / f"run_{k}.log"
                with log.open("w") as handle:
                    code = subprocess.call(command, stdout=handle, stderr=subprocess.STDOUT, env=env)
                record = {"run": k, "exit_code": code, "wall_time_s": time.perf_counter() - began,
                          "load_average_1min": _load_average(), "log": str(log)}
                if not args.command:
                    record.update(_demo_figures(out / f"run_{k}"))
                runs.append(record)
                print(_line(record), flush=True)
        finally:
            _stop_load(load)
    passed = sum(r["exit_code"] == 0 for r in runs)
    summary = {"runs": runs, "passed": passed, "busy": args.busy, "burst": args.burst,
               "command": args.command or "aerial-cap demo --scenario pipe"}
    (out / "load_test.json").write_text(json.dumps(summary, indent=2))
    print(f"{passed}/{len(runs)} runs passed; wrote {out / 'load_test.json'}")
    return 0 if passed == len(runs) else 1


def _line(r: dict) -> str:
    text = (f"run {r['run']}: exit {r['exit_code']} in {r['wall_time_s']:.1f} s "
            f"(load average {r['load_average_1min']:.1f})")
    if r.get("executed_vs_predicted_max_m") is not None:
        text += (f"; planning {float(r['planning_time_s']):.2f} s, executed vs predicted "
                 f"{1000 * r['executed_vs_predicted_max_m']:.4f} mm, real-time factor {r['real_time_factor']:.3f}")
    if r.get("failure"):
        text += f"; FAILED: {r['failure']}"
    return text
