"""`aerial-cap load-test`: runs a command N times beside the load it starts, reports every run, and leaves no load
process behind."""
import json
import subprocess
import sys
import time


def _load_test(tmp_path, command, *extra):
    return subprocess.run([sys.executable, "-m", "aerial_cap_planner.cli", "load-test", "--runs", "2",
                           "--command", command, "--out", str(tmp_path), *extra],
                          capture_output=True, text=True, timeout=300)


def _alive(pids):
    """The processes among pids that still run (a zombie has ended)."""
    alive = []
    for pid in pids:
        try:
            state = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            continue
        if state != "Z":
            alive.append(pid)
    return alive


def test_runs_the_command_beside_the_load_and_stops_the_load(tmp_path):
    marker = tmp_path / "seen"
    # The command records the load average and the CPU-bound processes it sees beside it (children of the
    # load-test process), and lasts at least 0.3 s.
    probe = (f"{sys.executable} -c \"import os, time; p = os.getppid(); "
             f"kids = open(f'/proc/{{p}}/task/{{p}}/children').read().split(); "
             f"busy = [k for k in kids if int(k) != os.getpid()]; "
             f"open('{marker}', 'a').write(str(os.getloadavg()[0]) + ' ' + ' '.join(busy) + chr(10)); "
             f"time.sleep(0.3)\"")
    began = time.perf_counter()
    result = _load_test(tmp_path, probe, "--busy", "2", "--burst", "on")
    elapsed = time.perf_counter() - began
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "load_test.json").read_text())
    assert report["passed"] == 2 and [r["exit_code"] for r in report["runs"]] == [0, 0]
    assert "2/2 runs passed" in result.stdout
    seen = [line.split() for line in marker.read_text().splitlines()]
    assert len(seen) == 2 and all(len(pids) == 1 + 3 for pids in seen)  # two busy loops and the burst
    assert _alive([int(p) for p in seen[0][1:]]) == []                   # all stopped at the end
    # Each run's wall time is the command's (at least its 0.3 s, together within the whole load test), and its
    # load average the one of the moment the run ended: within 1.0 of what the command saw (the kernel updates the
    # 1-minute average every 5 s by 8 % of the difference to the number of runnable tasks: < 1.0 below 12 tasks).
    walls = [r["wall_time_s"] for r in report["runs"]]
    assert all(w >= 0.3 for w in walls) and sum(walls) < elapsed
    assert all(abs(r["load_average_1min"] - float(line[0])) < 1.0 for r, line in zip(report["runs"], seen))


def test_a_failing_command_fails_the_load_test(tmp_path):
    result = _load_test(tmp_path, f"{sys.executable} -c \"raise SystemExit(3)\"", "--busy", "1", "--burst", "off")
    assert result.returncode == 1
    report = json.loads((tmp_path / "load_test.json").read_text())
    assert report["passed"] == 0 and all(r["exit_code"] == 3 for r in report["runs"])
