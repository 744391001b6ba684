"""pydocstyle over the package and its tests, as the ROS 2 `examples` packages run ament_pep257, with the
selection of setup.cfg [pydocstyle]."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.linter
def test_pep257():
    # The venv's own pydocstyle (pinned in requirements.txt), run from the repository so that setup.cfg applies.
    result = subprocess.run([sys.executable, "-m", "pydocstyle", "aerial_cap_planner", "test", "setup.py", "config"],
                            cwd=REPO, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, f"pydocstyle found problems:\n{result.stdout}{result.stderr}"
