"""ament_python package: installs the core library, the CLI and the ROS 2 node executables."""
import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "aerial_cap_planner"


def config_files():
    """Every file under config/, installed to share/<package>/config/<same subfolder>."""
    entries = {}
    for path in glob("config/**/*", recursive=True):
        if os.path.isfile(path):
            entries.setdefault(os.path.join("share", PACKAGE, os.path.dirname(path)), []).append(path)
    return sorted(entries.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        # `ros2 launch aerial_cap_planner demo.launch.py`
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
        *config_files(),
    ],
    install_requires=["setuptools"],
    # `pip install '.[ray]'`: campaigns (benchmark, compare) on Ray with --backend ray; `.[mujoco]`: the MuJoCo plant
    # (simulator_node engine: mujoco, aerial-cap bench-physics; make install installs it through requirements.txt).
    extras_require={"ray": ["ray==2.61.0"], "mujoco": ["mujoco==4.0.0"]},
    zip_safe=True,
    maintainer="aerial_cap_planner developers",
    maintainer_email="dev@aerial-cap.invalid",
    description="Control-aware motion planning for aerial manipulators (Tognon et al., RA-L 2018)",
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "aerial-cap = aerial_cap_planner.cli:main",
            "simulator_node = aerial_cap_planner.ros.simulator_node:main",
            "controller_node = aerial_cap_planner.ros.controller_node:main",
            "planner_node = aerial_cap_planner.ros.planner_node:main",
            "viz_node = aerial_cap_planner.ros.viz_node:main",
        ],
    },
)
