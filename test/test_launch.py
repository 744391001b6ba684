"""launch/demo.launch.py without launch itself (not on PyPI; docs/ros_interfaces.md, "Launch file", says where it
was run): the file compiles, declares its arguments, starts every node executable setup.py installs under the
node's own name with its shipped parameter file (viz_node only with `viz:=true`), and sets only parameters those
files have. test_colcon.py checks that it is installed."""
from __future__ import annotations

import ast
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
LAUNCH = REPO / "launch" / "demo.launch.py"


def calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "id", getattr(n.func, "attr", None)) == name]


def assigned(tree: ast.Module, name: str):
    """The literal value of a module-level `name = ...`."""
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f"no module-level {name} in {LAUNCH.name}")


def keyword(call: ast.Call, name: str):
    return next((k.value for k in call.keywords if k.arg == name), None)


def launch_tree() -> ast.Module:
    source = LAUNCH.read_text()
    compile(source, str(LAUNCH), "exec")
    return ast.parse(source)


def node_executables_of_setup() -> dict[str, str]:
    """The console scripts of setup.py other than the CLI (the node executables, lib/aerial_cap_planner/), each
    with the NODE_NAME its module gives the node."""
    setup = next(iter(calls(ast.parse((REPO / "setup.py").read_text()), "setup")))
    scripts = ast.literal_eval(keyword(setup, "entry_points"))["console_scripts"]
    names = {}
    for entry in scripts:
        executable, target = (part.strip() for part in entry.split("="))
        if executable == "aerial-cap":
            continue
        module = REPO.joinpath(*target.split(":")[0].split(".")).with_suffix(".py")
        names[executable] = next(ast.literal_eval(n.value) for n in ast.walk(ast.parse(module.read_text()))
                                 if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", None) == "NODE_NAME")
    return names


def parameter_keys(executable: str) -> set[str]:
    document = yaml.safe_load((REPO / "config" / "params" / f"{executable}.yaml").read_text())
    return set(document["/**"]["ros__parameters"])


def test_generates_a_description_of_declared_arguments():
    tree = launch_tree()
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in functions
    declared = {c.args[0].value: keyword(c, "default_value").value for c in calls(tree, "DeclareLaunchArgument")}
    assert declared == {"scenario": "pipe", "scenario_file": "", "lockstep": "true", "viz": "false"}
    # every LaunchConfiguration refers to a declared argument
    used = {c.args[0].value for c in calls(tree, "LaunchConfiguration") if isinstance(c.args[0], ast.Constant)}
    assert used | set(assigned(tree, "OPTIONAL").values()) == set(declared)


def test_starts_the_installed_executables_with_their_parameter_files():
    tree = launch_tree()
    nodes = assigned(tree, "NODES")
    assert nodes == node_executables_of_setup()
    assert set(nodes) == {"simulator_node", "controller_node", "planner_node", "viz_node"}
    # one Node action per executable, of this package, parameter file first
    (node,) = calls(tree, "Node")
    assert keyword(node, "package").id == "PACKAGE" and assigned(tree, "PACKAGE") == "aerial_cap_planner"
    assert keyword(node, "executable").id == "executable" and keyword(node, "name").id == "name"
    first = keyword(node, "parameters").elts[0]
    assert ast.unparse(first) == "os.path.join(params, f'{executable}.yaml')"
    assert any(ast.unparse(c) == "os.path.join(get_package_share_directory(PACKAGE), 'config', 'params')"
               for c in calls(tree, "join"))
    for executable in nodes:
        assert (REPO / "config" / "params" / f"{executable}.yaml").is_file(), executable


def test_viz_node_only_on_request():
    """viz_node (a WebSocket server) starts only with viz:=true; the three nodes of the demo always start."""
    tree = launch_tree()
    optional = assigned(tree, "OPTIONAL")
    assert optional == {"viz_node": "viz"}
    declared = {c.args[0].value: c for c in calls(tree, "DeclareLaunchArgument")}
    assert keyword(declared["viz"], "default_value").value == "false"
    assert ast.literal_eval(keyword(declared["viz"], "choices")) == ["true", "false"]
    (node,) = calls(tree, "Node")
    condition = keyword(node, "condition")
    assert ast.unparse(condition) == (
        "IfCondition(LaunchConfiguration(OPTIONAL[executable])) if executable in OPTIONAL else None")


def test_sets_only_parameters_the_nodes_have():
    tree = launch_tree()
    scene = next(n.value for n in ast.walk(tree) if isinstance(n, ast.Assign) and n.targets[0].id == "scene")
    keys = {k.value for k in scene.keys}
    own = next(n.value for n in ast.walk(tree) if isinstance(n, ast.Assign) and n.targets[0].id == "own")
    per_node = {k.value: {kk.value for kk in v.keys} for k, v in zip(own.keys, own.values)}
    assert keys == {"scenario", "scenario_file"} and per_node == {"simulator_node": {"lockstep"}}
    for executable in assigned(tree, "NODES"):
        assert keys | per_node.get(executable, set()) <= parameter_keys(executable), executable
    # the simulator is the clock; the controller and the planner run on its /clock
    assert "use_sim_time" not in parameter_keys("simulator_node")
    for executable in ("controller_node", "planner_node"):
        assert yaml.safe_load((REPO / "config" / "params" / f"{executable}.yaml").read_text())[
            "/**"]["ros__parameters"]["use_sim_time"] is True
