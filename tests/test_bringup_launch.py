"""The launch file names only packages, executables, parameter files and parameters that exist.

launch and launch_ros are not installable here (docs/nodes.md), so the file is read, not run: every ``Node``
action's package, executable and parameter file, and every parameter it sets, is checked against the workspace.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import yaml

from ebrake_controller.parameters import flatten

SRC = Path(__file__).resolve().parents[1] / "src"
LAUNCH = SRC / "ebrake_bringup" / "launch" / "landing.launch.py"


def _nodes() -> list[dict]:
    """Each Node(...) of the launch file: package, executable, name, parameter files and parameter names."""
    nodes = []
    for call in ast.walk(ast.parse(LAUNCH.read_text())):
        if not (isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node"):
            continue
        kw = {k.arg: k.value for k in call.keywords}
        files, names = [], {}
        for item in kw["parameters"].elts:
            if isinstance(item, ast.Call):  # _parameter_file("package", "file.yaml")
                files.append(tuple(a.value for a in item.args))
            else:  # a dict: constants as values, launch arguments as their names
                for key, value in zip(item.keys, item.values, strict=True):
                    names[key.value] = value.value if isinstance(value, ast.Constant) else value.id
        nodes.append({
            "package": kw["package"].value, "executable": kw["executable"].value, "name": kw["name"].value,
            "files": files, "parameters": names,
        })  # fmt: skip
    return nodes


def _arguments() -> list[str]:
    tree = ast.parse(LAUNCH.read_text())
    value = next(n.value for n in tree.body if isinstance(n, ast.Assign) and n.targets[0].id == "ARGUMENTS")
    return [name for name, _, _ in ast.literal_eval(value)]


def test_every_node_names_a_real_package_executable_and_parameter_file():
    nodes = _nodes()
    assert sorted(n["name"] for n in nodes) == ["controller", "estimator", "sim"]
    depends = re.findall(r"<exec_depend>(\w+)</exec_depend>", (SRC / "ebrake_bringup" / "package.xml").read_text())
    for node in nodes:
        package = SRC / node["package"]
        assert (package / "package.xml").is_file(), node
        assert node["package"] in depends, node
        entry_points = re.findall(r'"(\w+) = [\w.]+:main"', (package / "setup.py").read_text())
        assert node["executable"] in entry_points, (node, entry_points)
        for owner, file_name in node["files"]:
            assert owner == node["package"] and (package / "config" / file_name).is_file(), node
            doc = yaml.safe_load((package / "config" / file_name).read_text())
            declared = set(flatten(doc["/**"]["ros__parameters"])) | {"use_sim_time"}
            assert set(node["parameters"]) <= declared, (node, set(node["parameters"]) - declared)


def test_the_simulator_is_the_clock_and_waits_for_both_listeners():
    """The sim refuses sim time (it publishes /clock); the other two follow it; step 0 waits for both of them."""
    by_name = {n["name"]: n["parameters"] for n in _nodes()}
    assert by_name["sim"]["use_sim_time"] is False and by_name["sim"]["min_subscribers"] == 2
    assert by_name["estimator"]["use_sim_time"] is True and by_name["controller"]["use_sim_time"] is True
    assert by_name["sim"]["seed"] == by_name["estimator"]["seed"] == "seed"  # one seed for noise and masks


def test_every_argument_is_declared_and_used():
    names = _arguments()
    assert names == ["scenario", "policy", "seed", "kind"]
    passed = {value for node in _nodes() for value in node["parameters"].values() if isinstance(value, str)}
    assert set(names) <= passed, set(names) - passed
    setup = (SRC / "ebrake_bringup" / "setup.py").read_text()
    assert 'glob("launch/*.launch.py")' in setup
