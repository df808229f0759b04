"""Every node's parameters: descriptors (ranges, read-only), the YAML defaults files and docs/nodes.md agree.

Each node is built in this process (nothing runs). What it declares is the truth for the YAML files
and the tables of docs/nodes.md; which parameters it applies at runtime (the controller's core
parameters, ``ebrake_controller.parameters.PARAMETERS``, and nothing else) is the truth for the
read-only flags.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from ebrake_controller.controller_node import ControllerNode
from ebrake_controller.parameters import PARAMETERS as CORE_PARAMETERS
from ebrake_controller.parameters import read_parameters
from ebrake_estimator.estimator_node import EstimatorNode
from ebrake_sim.sim_node import SimNode

ROOT = Path(__file__).resolve().parents[2]
NODES = {"sim": SimNode, "estimator": EstimatorNode, "controller": ControllerNode}
EXECUTABLES = {"sim": "ebrake_sim sim_node", "estimator": "ebrake_estimator estimator_node",
               "controller": "ebrake_controller controller_node"}  # fmt: skip
RCLPY_OWN = {"use_sim_time", "start_type_description_service"}
"""Parameters rclpy declares on every node itself (not ours to describe)."""
RUNTIME = {"sim": set(), "estimator": set(), "controller": set(CORE_PARAMETERS)}
"""What each node applies while it runs: the controller reconfigures its core; everything else is read at start."""
YAML_FILES = {
    "sim": ROOT / "src/ebrake_sim/config/sim.yaml",
    "estimator": ROOT / "src/ebrake_estimator/config/estimator.yaml",
    "controller": ROOT / "src/ebrake_controller/config/controller.yaml",
}
COMPLETE_YAML = {"sim", "estimator"}
"""Files that hold every parameter of their node; controller.yaml holds the core's (its node-only ones: the docs)."""
DOC_SECTIONS = {"`sim_node`": ("sim",), "`estimator_node`": ("estimator",), "`controller_node`": ("controller",),
                "Measurement limits": ("estimator", "controller")}  # fmt: skip
PARAMETER_CELL = re.compile(r"`([\w.*]+)`")
RANGE = re.compile(r"^[\[(]([^,]+), ([^\])]+)[\])]")
NUMERIC = (int, float)


@pytest.fixture(scope="module")
def declared(ros_domain) -> Iterator[dict[str, tuple[Node, dict[str, tuple[object, ParameterDescriptor]]]]]:
    """Each node, built with its defaults, and its own parameters: name -> (default, descriptor)."""
    built: dict[str, Node] = {}
    try:
        for key, cls in NODES.items():
            built[key] = cls()
        yield {
            key: (
                node,
                {
                    name: (node.get_parameter(name).value, node.describe_parameter(name))
                    for name in node.list_parameters([], 0).names
                    if name not in RCLPY_OWN
                },
            )  # fmt: skip
            for key, node in built.items()
        }
    finally:
        for node in built.values():
            node.destroy_node()


def _is_number(value: object) -> bool:
    return isinstance(value, NUMERIC) and not isinstance(value, bool)


def _number(text: str) -> float:
    """A number of the docs' range column: ``0.5``, ``1e6``, ``inf``, ``2^31 - 1``."""
    power = re.fullmatch(r"2\^(\d+) - 1", text.strip())
    return 2 ** int(power.group(1)) - 1 if power else float(text)


def _choices(descriptor: ParameterDescriptor) -> set[str]:
    constraints = descriptor.additional_constraints
    return set(constraints.split("one of: ", 1)[1].split(", ")) if "one of: " in constraints else set()


@pytest.mark.parametrize("key", sorted(NODES))
def test_every_numeric_parameter_has_a_range_holding_its_default(declared, key):
    _, params = declared[key]
    numeric = {name: value for name, (value, _) in params.items() if _is_number(value)}
    assert numeric, key
    for name, value in numeric.items():
        descriptor = params[name][1]
        ranges = descriptor.integer_range if isinstance(value, int) else descriptor.floating_point_range
        assert len(ranges) == 1, f"{key}: {name} has no range"
        assert ranges[0].from_value <= value <= ranges[0].to_value, (key, name, value, ranges[0])


@pytest.mark.parametrize("key", sorted(NODES))
def test_a_dump_loaded_back_at_runtime_is_applied_or_refused_as_read_only(declared, key):
    """What ``ros2 param dump`` then ``load`` does: set each parameter to the value it has."""
    node, params = declared[key]
    assert {name for name, (_, d) in params.items() if not d.read_only} == RUNTIME[key]
    for name, (value, descriptor) in params.items():
        (result,) = node.set_parameters([Parameter(name, value=value)])
        if descriptor.read_only:
            assert not result.successful and "read-only" in result.reason, (key, name, result)
        else:
            assert result.successful, (key, name, result.reason)


@pytest.mark.parametrize("key", sorted(NODES))
def test_the_yaml_defaults_file_holds_the_declared_defaults(declared, key):
    _, params = declared[key]
    in_file = read_parameters(YAML_FILES[key])
    if key in COMPLETE_YAML:
        assert set(in_file) == set(params), key
    else:
        assert set(in_file) == set(CORE_PARAMETERS) < set(params)
    for name, value in in_file.items():
        default = params[name][0]
        assert (type(value), value) == (type(default), default), (key, name)


def _doc_rows() -> dict[str, dict[str, tuple[str, str, str]]]:
    """Parameter rows of docs/nodes.md by node: name -> (default, range, runtime) cells."""
    rows: dict[str, dict[str, tuple[str, str, str]]] = {key: {} for key in NODES}
    for section in (ROOT / "docs" / "nodes.md").read_text().split("\n## ")[1:]:
        title, _, body = section.partition("\n")
        for line in body.splitlines():
            cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
            name = PARAMETER_CELL.fullmatch(cells[0])
            if len(cells) != 5 or name is None or name.group(1).endswith(".*"):
                continue
            for key in DOC_SECTIONS[title]:
                assert name.group(1) not in rows[key], (key, name.group(1))
                rows[key][name.group(1)] = (cells[1], cells[2], cells[3])
    return rows


@pytest.mark.parametrize("key", sorted(NODES))
def test_the_docs_name_each_parameter_with_its_default_range_and_runtime(declared, key):
    _, params = declared[key]
    rows = _doc_rows()[key]
    assert set(rows) == set(params), (key, "only in the docs", set(rows) - set(params), "not", set(params) - set(rows))
    for name, (default_cell, range_cell, runtime) in rows.items():
        default, descriptor = params[name]
        documented = yaml.safe_load(default_cell.strip("`"))
        assert (type(documented), documented) == (type(default), default), (key, name, default_cell)
        assert runtime.split()[0] == ("no" if descriptor.read_only else "yes"), (key, name, runtime)
        if _is_number(default):
            r = (descriptor.integer_range or descriptor.floating_point_range)[0]
            match = RANGE.match(range_cell)
            assert match, (key, name, range_cell)
            assert (_number(match.group(1)), _number(match.group(2))) == (r.from_value, r.to_value), (key, name)
        if _choices(descriptor):
            assert set(re.findall(r"`(\w+)`", range_cell)) == _choices(descriptor), (key, name, range_cell)


def test_the_docs_name_each_executable_with_its_node(declared):
    text = (ROOT / "docs" / "nodes.md").read_text()
    named = dict(re.findall(r"^\| `(\w+ \w+)` \| `(\w+)`", text, re.MULTILINE))
    assert named == {EXECUTABLES[key]: node.get_name() for key, (node, _) in declared.items()}
