"""Helpers for tests that use the shipped scenes."""
from __future__ import annotations


def without_margin(scenario):
    """The scenario with no safety margin (clearance 0): for tests of the planner's and the loop's mechanics on
    the shipped scenes, which were designed before the margin (passages 6.5 cm wider than the vehicle on each
    side). The margin itself is tested in test_scene_geometry.py; its effect on these scenes is measured in
    docs/planner.md."""
    from dataclasses import replace
    return replace(scenario, clearance=0.0)
