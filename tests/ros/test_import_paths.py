"""What the run-time paths import: no torch or scipy where unused, no simulator in the estimator and controller.

Torch and scipy take seconds to import and neither is used on the orchestrator's or the simulator's and
controller nodes' paths (torch is for training, scipy for calibration), so pulling them back in (one import of
a training or calibration module) would put seconds before the first step of every run. A wrong command-line
argument is reported before rclpy is imported. The estimator and controller nodes share what they need with
the simulator through ebrake_common, so a brake computer runs them without the simulator installed.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("torch", "scipy")
RUN_TIME_MODULES = [
    "ebrake_sim.sim_node",
    "ebrake_controller.controller_node",
    "ebrake_bringup.orchestrator",
    "ebrake_bringup.bag_result",
    "ebrake_bringup.report",
]
"""What ``scripts/run_landing.py`` imports (graph, then the bag's result and the report) and the two nodes' modules."""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT / "scripts"), env.get("PYTHONPATH", "")]))
    return env


@pytest.mark.parametrize("module", RUN_TIME_MODULES)
def test_run_time_module_imports_no_torch_or_scipy(module):
    code = f"import sys, {module}; print(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == [], f"{module} imports {proc.stdout.split()}"


@pytest.mark.parametrize("module", ["ebrake_estimator.estimator_node", "ebrake_controller.controller_node"])
def test_estimator_and_controller_nodes_import_nothing_of_the_simulator(module):
    code = f"import sys, {module}; print(' '.join(m for m in sys.modules if m.split('.')[0] == 'ebrake_sim'))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == [], f"{module} imports {proc.stdout.split()}"


@pytest.mark.parametrize("argv", [["--policy", "bogus"], ["--seed", "-1"], ["--scenario", "no_such_runway"]])
def test_wrong_argument_is_reported_before_anything_heavy_is_imported(argv, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-X", "importtime", str(ROOT / "scripts" / "run_landing.py"), *argv, "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "error:" in proc.stderr and argv[0] in proc.stderr, proc.stderr[-2000:]
    imported = {line.split("|")[-1].strip() for line in proc.stderr.splitlines() if line.startswith("import time:")}
    assert not imported & {"rclpy", *HEAVY}, sorted(imported & {"rclpy", *HEAVY})
