"""The installed workspace has the layout `ros2 run` and the ament index expect."""

from __future__ import annotations

import configparser
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory, get_packages_with_prefixes

ROOT = Path(__file__).resolve().parents[2]
COMMAND_PACKAGES = ["ebrake_sim", "ebrake_estimator", "ebrake_controller", "ebrake_bringup"]
"""The packages with ``ros2 run`` executables: the three nodes and the tools' commands."""
PYTHON_PACKAGES = ["ebrake_common", *COMMAND_PACKAGES]
ALL_PACKAGES = ["ebrake_msgs", *PYTHON_PACKAGES]


def console_scripts(package: str) -> list[str]:
    """Executable names declared in the package's setup.py entry points."""
    text = (ROOT / "src" / package / "setup.py").read_text()
    block = text.split('"console_scripts": [', 1)[1].split("]", 1)[0]
    return [line.split("=")[0].strip().strip('"') for line in block.splitlines() if "=" in line]


@pytest.mark.parametrize("package", ALL_PACKAGES)
def test_package_is_in_ament_index_with_manifest(package):
    assert package in get_packages_with_prefixes()
    manifest = Path(get_package_share_directory(package)) / "package.xml"
    root = ET.parse(manifest).getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == package
    assert root.findtext("license") == "Apache-2.0"


@pytest.mark.parametrize("package", COMMAND_PACKAGES)
def test_executables_are_where_ros2_run_looks(package):
    scripts = console_scripts(package)
    assert scripts, f"{package} declares no console script"
    for name in scripts:
        path = Path(get_package_prefix(package)) / "lib" / package / name
        assert path.is_file() and path.stat().st_mode & 0o111, f"{path} missing or not executable"


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_setup_cfg_installs_scripts_under_lib_package(package):
    cfg = configparser.ConfigParser(interpolation=None)
    cfg.read(ROOT / "src" / package / "setup.cfg")
    assert cfg["develop"]["script_dir"] == f"$base/lib/{package}"
    assert cfg["install"]["install_scripts"] == f"$base/lib/{package}"
    assert (ROOT / "src" / package / "resource" / package).is_file()


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_python_package_manifest_lists_its_imports(package):
    """Every ebrake package a package imports is an exec_depend of its package.xml."""
    root = ET.parse(ROOT / "src" / package / "package.xml").getroot()
    depends = {e.text for e in root.iter() if e.tag in ("exec_depend", "depend")}
    sources = "\n".join(p.read_text() for p in (ROOT / "src" / package / package).rglob("*.py"))
    for other in ALL_PACKAGES:
        if other != package and (f"from {other}" in sources or f"import {other}" in sources):
            assert other in depends, f"{package} imports {other} but package.xml does not depend on it"
    if "import rclpy" in sources or "from rclpy" in sources:
        assert "rclpy" in depends
