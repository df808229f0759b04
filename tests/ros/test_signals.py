"""Stop signals at any moment: every node exits 0 and the orchestrator 130, without traceback, leaving no process.

The long randomized run (hundreds of process cycles) is ``scripts/signal_cycles.py``; the suite runs
a short one with a fresh seed each time (printed on failure), and the cases that used to fail.
"""

from __future__ import annotations

import random
import signal
import sys
import time
from pathlib import Path

import pytest

from ebrake_bringup.interrupts import EXIT_INTERRUPTED
from ebrake_bringup.processes import NodeProcess, executable_path, ros_arguments, wait_until
from ebrake_bringup.signal_cycles import RUN_LANDING, graph_cycle, nodes_left, orchestrator_cycle

SUITE_GRAPH_CYCLES = 1
"""Graph cycles in the suite (4 signalled processes each); the long run is scripts/signal_cycles.py."""


def test_randomized_signal_cycles_leave_no_bad_exit(ros_env, tmp_path):
    seed = random.randrange(2**31)
    rng = random.Random(seed)
    outcomes = []
    for i in range(SUITE_GRAPH_CYCLES):
        outcomes += graph_cycle(ros_env, tmp_path / f"graph{i}", rng, max_delay=6.0)
    outcomes += orchestrator_cycle(ros_env, tmp_path / "orchestrator", rng, max_delay=10.0)
    bad = [f"{o.name} {o.pattern} at {o.delay:.2f} s: {'; '.join(o.problems)}" for o in outcomes if o.bad]
    assert len(outcomes) == 4 * SUITE_GRAPH_CYCLES + 1
    assert not bad, f"seed {seed}: {bad}"


def _node(name: str, package: str, executable: str, env, log: Path) -> NodeProcess:
    argv = [str(executable_path(package, executable)), *ros_arguments(name)]
    return NodeProcess(name, argv, dict(env), log, hold_stop_signals=True)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_stop_during_the_imports_ends_the_node_with_status_0(ros_env, launcher, tmp_path, sig):
    """Sent before the node could handle it (still importing): held, then honoured without a traceback."""
    node = launcher.add(
        _node("controller", "ebrake_controller", "controller_node", ros_env, tmp_path / "c.log").start()
    )
    time.sleep(0.2)
    node.process.send_signal(sig)
    assert node.wait(30) == 0, node.log_tail()
    assert "Traceback" not in node.log_tail()


def test_sighup_stops_a_running_node_like_sigterm(ros_env, launcher, tmp_path):
    node = launcher.add(
        _node("controller", "ebrake_controller", "controller_node", ros_env, tmp_path / "c.log").start()
    )
    assert wait_until(lambda: "policy" in node.log_tail(), 60.0), node.log_tail()
    node.process.send_signal(signal.SIGHUP)
    assert node.wait(30) == 0, node.log_tail()
    assert "Traceback" not in node.log_tail()


@pytest.mark.parametrize("gap", [0.0, 0.05, 0.3])
def test_double_sigint_while_the_node_stops_exits_0(ros_env, launcher, tmp_path, gap):
    """The second Ctrl-C of ``ros2 launch`` lands in ``destroy_node`` or in the interpreter's exit."""
    node = launcher.add(
        _node("controller", "ebrake_controller", "controller_node", ros_env, tmp_path / "c.log").start()
    )
    assert wait_until(lambda: "policy" in node.log_tail(), 60.0), node.log_tail()
    node.process.send_signal(signal.SIGINT)
    time.sleep(gap)
    if node.returncode is None:
        node.process.send_signal(signal.SIGINT)
    assert node.wait(30) == 0, node.log_tail()
    assert "Traceback" not in node.log_tail()


@pytest.mark.parametrize("pattern", [(signal.SIGTERM,), (signal.SIGHUP,), (signal.SIGINT, signal.SIGINT)])
def test_the_orchestrator_stops_every_node_before_it_exits(ros_env, tmp_path, pattern):
    """SIGTERM, SIGHUP or a double Ctrl-C 0.25 s apart: status 130, and no node outlives it (nor its domain)."""
    out = tmp_path / "landing"
    argv = [sys.executable, str(RUN_LANDING), "--scenario", "Dry", "--policy", "fixed", "--out", str(out)]
    proc = NodeProcess("run_landing", argv, dict(ros_env), tmp_path / "run_landing.log", hold_stop_signals=True)
    proc.start()
    try:
        assert wait_until(lambda: (out / "logs" / "controller.log").exists(), 60.0), proc.log_tail()
        for i, sig in enumerate(pattern):
            time.sleep(0.25 if i else 0.5)
            proc.process.send_signal(sig)
        assert proc.wait(60) == EXIT_INTERRUPTED, proc.log_tail()
    finally:
        proc.stop(grace=1.0)
    assert nodes_left(out / "logs") == []
    assert "every node was stopped" in proc.log_tail()
    assert "Traceback" not in proc.log_tail()
