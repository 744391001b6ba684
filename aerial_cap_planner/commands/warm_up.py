"""`aerial-cap warm-up`: compile the numba kernels into their on-disk cache (run by `make install`; after a
colcon build run it with the install's interpreter: that copy of the package has a cache of its own)."""
from __future__ import annotations

import argparse

from aerial_cap_planner.commands.options import add_scenario_arguments, load_scenario_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser, default="pipe")


def run(args) -> int:
    import numba

    from aerial_cap_planner.core import warm_up

    scenario = load_scenario_from_args(args)
    print(f"compiling the kernels into numba's cache (loaded from it when already there; cache of "
          f"{warm_up.__file__.rsplit('/core/', 1)[0]}) ...", flush=True)
    report = warm_up.warm_up_kernels(scenario)
    for what, seconds in report.steps:
        print(f"  {what}: {seconds:.2f} s")
    print(f"kernels ready after {report.seconds:.1f} s (numba {numba.__version__})")
    return 0
