"""flake8 over the package and its tests, as the ROS 2 `examples` packages run it (ament_flake8's test), with the
options of setup.cfg [flake8]."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.linter
def test_flake8():
    # The venv's own flake8 (pinned in requirements.txt), run from the repository so that setup.cfg applies.
    result = subprocess.run([sys.executable, "-m", "flake8", "aerial_cap_planner", "test", "setup.py", "config"],
                            cwd=REPO, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, (f"flake8 found {len(result.stdout.splitlines())} problem(s):\n"
                                    f"{result.stdout}{result.stderr}")
