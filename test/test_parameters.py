"""Parameters declared once (core/parameters.py, ros/parameters.py): the shipped params YAML files hold exactly the
declared parameters at their declared defaults, the manual names each of them, and the generated command-line
options and checks behave like the nodes' (bad value -> status 2 with the reason, integers accepted for floats)."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from aerial_cap_planner.cli import build_parser
from aerial_cap_planner.commands.plan import planner_config_from_args
from aerial_cap_planner.core.parameters import Parameter, ParameterError, declared, positive
from aerial_cap_planner.core.planning.planner import PlannerConfig
from aerial_cap_planner.core.planning.shortcut import ShortcutConfig
from aerial_cap_planner.ros import parameters as P

REPO = Path(__file__).resolve().parents[1]
NODES = {"simulator_node": P.SIMULATOR_PARAMETERS, "controller_node": P.CONTROLLER_PARAMETERS,
         "planner_node": P.PLANNER_PARAMETERS, "viz_node": P.VIZ_PARAMETERS}
# rclpy's own parameter, not one of ours: the shipped files set it for the nodes that run on the simulator's clock.
ROS_OWN = {"use_sim_time"}


@pytest.mark.parametrize("node", NODES)
def test_shipped_params_file_is_the_declared_defaults(node):
    document = yaml.safe_load((REPO / "config" / "params" / f"{node}.yaml").read_text())
    shipped = document["/**"]["ros__parameters"]
    declared_names = [p.name for p in NODES[node]]
    assert len(declared_names) == len(set(declared_names)), "a parameter name declared twice"
    assert sorted(set(shipped) - ROS_OWN) == sorted(declared_names)
    for p in NODES[node]:
        value = shipped[p.name]
        default = list(p.default) if isinstance(p.default, tuple) else p.default
        assert value == default and type(p.convert(value)) is type(p.default), (p.name, value, p.default)


@pytest.mark.parametrize("node", NODES)
def test_the_manual_names_every_parameter(node):
    manual = (REPO / "docs" / "ros_interfaces.md").read_text()
    assert [p.name for p in NODES[node] if f"`{p.name}`" not in manual] == []


def test_the_planner_defaults_are_declared_once():
    # The planner node, `aerial-cap plan` and PlannerConfig() read the same declarations.
    node = {p.name: p.default for p in P.PLANNER}
    config, shortcut = PlannerConfig(), ShortcutConfig()
    assert (node["time_limit"], node["max_iterations"], node["flexible"], node["shortcut_attempts"]) == (
        config.time_limit, config.max_iterations, config.flexible, shortcut.attempts) == (30.0, 20000, "global", 30)
    args = build_parser().parse_args(["plan", "--scenario", "pipe", "--out", "unused"])
    assert planner_config_from_args(args) == config and args.shortcut == shortcut.attempts


def test_command_line_accepts_integers_for_floats_and_exits_2_with_the_reason(capsys):
    args = build_parser().parse_args(["plan", "--scenario", "pipe", "--out", "unused", "--time-limit", "5",
                                      "--max-iterations", "300", "--flexible", "off"])
    config = planner_config_from_args(args)
    assert config.time_limit == 5.0 and isinstance(config.time_limit, float) and config.max_iterations == 300
    for option, value, reason in (("--time-limit", "0", "time_limit must be > 0"),
                                  ("--max-iterations", "-3", "max_iterations must be > 0"),
                                  ("--seed", "-1", "seed must be >= 0")):
        args = build_parser().parse_args(["plan", "--scenario", "pipe", "--out", "unused", option, value])
        with pytest.raises(SystemExit) as exit_info:
            planner_config_from_args(args)
        assert exit_info.value.code == 2 and reason in capsys.readouterr().err


def test_conversion_and_checks_are_the_nodes():
    rate = Parameter("rate", "rate", 250.0, "Hz", "control rate", positive)
    assert rate.convert(500) == 500.0 and type(rate.convert(500)) is float
    for bad, words in ((True, "a number"), ("fast", "a number"), (float("nan"), "a number"), (0.0, "> 0")):
        with pytest.raises(ParameterError, match=words):
            rate.convert(bad)
    (attempts,) = declared(ShortcutConfig, "attempts", rename={"attempts": "shortcut_attempts"})
    assert attempts.convert(4.0) == 4 and attempts.problem(2.5) == "shortcut_attempts must be an integer, got 2.5"
    (disturbance,) = declared(P.SimulationConfig, "disturbance")
    assert disturbance.problem([1, 2, 3]) == "disturbance must be a list of 6 numbers, got [1, 2, 3]"
    (failsafe,) = declared(P.SimulatorNodeSettings, "failsafe")
    assert failsafe.problem("explode") == "failsafe must be one of hold, hover, got 'explode'"
    assert failsafe.description() == "stale-command behaviour: hold (tip pose) or hover (one of hold, hover)"
    with pytest.raises(ValueError, match="flexible must be one of off, local, global"):
        PlannerConfig(flexible="sometimes")
    with pytest.raises(KeyError, match="declares no parameter 'seed'"):
        declared(ShortcutConfig, "seed")
