"""Node processes stop cleanly, with everything they started, even when the caller fails."""

from __future__ import annotations

import os
import sys

import pytest

from ebrake_bringup.processes import NodeGroup, NodeProcess, ros_arguments, wait_until

SPAWNS_GRANDCHILD = (
    "import subprocess, sys, time\n"
    "child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])\n"
    "print(child.pid, flush=True)\n"
    "time.sleep(60)\n"
)
IGNORES_SIGINT = "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\ntime.sleep(60)\n"


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie still answers kill(0); it is gone for our purposes once reaped or defunct.
    with open(f"/proc/{pid}/stat") as stat:
        return stat.read().split()[2] != "Z"


def test_group_stops_children_and_grandchildren_when_the_block_raises(tmp_path):
    log = tmp_path / "spawner.log"
    with pytest.raises(RuntimeError), NodeGroup() as group:
        node = group.add(
            NodeProcess("spawner", [sys.executable, "-c", SPAWNS_GRANDCHILD], dict(os.environ), log).start()
        )
        assert wait_until(lambda: log.exists() and log.read_text().strip(), timeout=10)
        grandchild = int(log.read_text().split()[0])
        raise RuntimeError("test body failed")
    assert node.returncode is not None
    assert wait_until(lambda: not alive(grandchild), timeout=5)


def test_stop_escalates_past_a_child_that_ignores_sigint():
    node = NodeProcess("stubborn", [sys.executable, "-c", IGNORES_SIGINT], dict(os.environ)).start()
    wait_until(lambda: False, timeout=0.3)  # give it time to install its handler
    code = node.stop(grace=0.5)
    assert code is not None and code < 0


def test_ros_arguments_render_parameters_like_the_ros2_cli():
    args = ros_arguments("sim", {"seed": 3, "noise": False, "gains": [1.0, 2.5], "scenario": "dry"}, "p.yaml")
    assert args == [
        "--ros-args",
        "-r",
        "__node:=sim",
        "--params-file",
        "p.yaml",
        "-p",
        "use_sim_time:=true",
        "-p",
        "seed:=3",
        "-p",
        "noise:=false",
        "-p",
        "gains:=[1.0,2.5]",
        "-p",
        "scenario:=dry",
    ]
