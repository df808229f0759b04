"""Randomized start/stop-signal cycles over the node processes and the orchestrator, with what counts as a bad exit.

One *graph cycle* starts the estimator, the controller, the simulator (a short lockstep roll) and the
recorder in a private ROS domain and sends each of them, at an independent random moment from its
start on (imports included), one of ``PATTERNS``: SIGINT, SIGTERM, or two signals a random gap
apart (a double Ctrl-C, or Ctrl-C then ``ros2 launch``'s SIGTERM). One *orchestrator cycle* does
the same to ``run_landing.py``. A process exit is good when its status is the expected one (0 for
a node, or a node that ended on its own first; 130 for the orchestrator, or 0 if it finished),
its log has no ``Traceback`` and no fatal-signal report, and nothing is left in its process group
(for the orchestrator: no node it started is left alive). Used by ``tests/ros/test_signals.py``
(a short run) and ``scripts/signal_cycles.py`` (the long one).
"""

from __future__ import annotations

import os
import random
import signal
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ebrake_bringup.interrupts import EXIT_INTERRUPTED
from ebrake_bringup.processes import NodeProcess, executable_path, ros_arguments
from ebrake_bringup.recorder import RECORD_SCRIPT, recorder_process

PATTERNS = ("INT", "TERM", "INT,INT", "INT,TERM")
"""Signal sequences sent to one process."""
BAD_LOG_MARKERS = ("Traceback", "Fatal Python error", "Segmentation fault")
"""Log text that makes an exit bad even with the right status."""
RUN_LANDING = Path(__file__).resolve().with_name("commands") / "run_landing.py"
EXIT_WAIT_S = 60.0
"""Wall seconds a signalled process gets to exit before the cycle calls it hung (and kills it)."""


@dataclass
class Outcome:
    """One signalled process of a cycle."""

    name: str
    pattern: str
    delay: float
    """Wall s from its start to the first signal."""
    code: int | None
    problems: list[str] = field(default_factory=list)

    @property
    def bad(self) -> bool:
        """True if the exit was not clean."""
        return bool(self.problems)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _send(proc: NodeProcess, pattern: str, gap: float) -> None:
    for i, name in enumerate(pattern.split(",")):
        if i:
            time.sleep(gap)
        if proc.returncode is None:
            try:
                os.killpg(proc.process.pid, getattr(signal, "SIG" + name))
            except ProcessLookupError:
                return


def _judge(proc: NodeProcess, pattern: str, delay: float, expected: tuple[int, ...]) -> Outcome:
    outcome = Outcome(proc.name, pattern, delay, None)
    try:
        outcome.code = proc.wait(EXIT_WAIT_S)
    except Exception:
        outcome.problems.append(f"still running {EXIT_WAIT_S:.0f} s after the signal")
        proc.stop(grace=1.0)
        outcome.code = proc.returncode
    if outcome.code not in expected:
        outcome.problems.append(f"exit status {outcome.code} (expected {' or '.join(map(str, expected))})")
    time.sleep(0.05)
    if _group_alive(proc.process.pid):
        outcome.problems.append("processes left in its group")
        os.killpg(proc.process.pid, signal.SIGKILL)
    log = proc.log_path.read_text(errors="replace") if proc.log_path and proc.log_path.exists() else ""
    outcome.problems += [f"log has {marker!r}" for marker in BAD_LOG_MARKERS if marker in log]
    return outcome


def graph_cycle(
    env: Mapping[str, str],
    workdir: Path,
    rng: random.Random,
    max_delay: float,
    hold: bool = True,
    record_script: Path = RECORD_SCRIPT,
    from_ready: bool = False,
) -> list[Outcome]:
    """Start the four graph processes and signal each at a random moment; the outcome of each.

    The moment is drawn from [0, ``max_delay``] s after the process started or, with ``from_ready``,
    after its first log line (each node logs once it is constructed, the recorder once it records).
    ``hold=False`` starts them without ``NodeProcess.hold_stop_signals`` and ``record_script`` may name
    another checkout's recorder: how the code before ``ebrake_common.ros.shutdown`` is measured.
    """
    workdir.mkdir(parents=True, exist_ok=True)
    sim_params = {"scenario": "Dry", "max_time": 1.0, "min_subscribers": 2, "start_timeout": 60.0}
    # The simulator is the clock source: it refuses use_sim_time true, which ros_arguments sets by default.
    sim_params["use_sim_time"] = False
    specs = [
        ("estimator", "ebrake_estimator", "estimator_node", {}),
        ("controller", "ebrake_controller", "controller_node", {"policy": "mlp"}),
        ("sim", "ebrake_sim", "sim_node", sim_params),
    ]
    procs = [
        NodeProcess(
            name,
            [str(executable_path(pkg, exe)), *ros_arguments(name, params)],
            dict(env),
            workdir / f"{name}.log",
            hold_stop_signals=hold,
        )
        for name, pkg, exe, params in specs
    ]
    recorder = recorder_process(workdir / "bag", env, ("/clock",), workdir / "recorder.log", script=record_script)
    recorder.hold_stop_signals = hold
    procs.append(recorder)
    plan = sorted(
        ((rng.uniform(0.0, max_delay), rng.choice(PATTERNS), rng.uniform(0.0, 0.4), p) for p in procs),
        key=lambda item: item[0],
    )
    for proc in procs:
        proc.start()
    started = time.monotonic()
    try:
        zero: dict[int, float] = {} if from_ready else {id(p): started for p in procs}
        waiting = list(plan)
        while waiting:
            now = time.monotonic()
            for item in list(waiting):
                delay, pattern, gap, proc = item
                if id(proc) not in zero and (proc.returncode is not None or proc.log_tail(1) or now > started + 120):
                    zero[id(proc)] = now
                if id(proc) in zero and now >= zero[id(proc)] + delay:
                    _send(proc, pattern, gap)
                    waiting.remove(item)
            time.sleep(0.005)
        return [_judge(proc, pattern, delay, (0,)) for delay, pattern, _, proc in plan]
    finally:
        for proc in procs:
            proc.stop(grace=1.0)


def orchestrator_cycle(env: Mapping[str, str], workdir: Path, rng: random.Random, max_delay: float) -> list[Outcome]:
    """Start ``run_landing.py`` (a short Dry roll) and signal it at a random moment; its outcome."""
    workdir.mkdir(parents=True, exist_ok=True)
    out = workdir / "landing"
    argv = [sys.executable, str(RUN_LANDING), "--scenario", "Dry", "--policy", "fixed", "--out", str(out)]
    proc = NodeProcess("run_landing", argv, dict(env), workdir / "run_landing.log", hold_stop_signals=True)
    delay, pattern, gap = rng.uniform(0.0, max_delay), rng.choice(PATTERNS), rng.uniform(0.0, 0.4)
    proc.start()
    try:
        time.sleep(delay)
        _send(proc, pattern, gap)
        outcome = _judge(proc, pattern, delay, (EXIT_INTERRUPTED, 0))
    finally:
        proc.stop(grace=1.0)
    # The orchestrator's nodes live in sessions of their own: none may outlive it.
    left = nodes_left(out / "logs")
    if left:
        outcome.problems.append(f"nodes left alive: {left}")
    return [outcome]


def nodes_left(log_dir: Path) -> list[str]:
    """Processes still running that write a log under ``log_dir`` (the orchestrator's children); killed."""
    left = []
    for proc_dir in Path("/proc").iterdir():
        if not proc_dir.name.isdigit():
            continue
        try:
            fds = list((proc_dir / "fd").iterdir())
            targets = {os.readlink(fd) for fd in fds}
        except OSError:
            continue
        if any(t.startswith(str(log_dir.resolve()) + "/") for t in targets):
            left.append(proc_dir.name)
            try:
                os.kill(int(proc_dir.name), signal.SIGKILL)
            except ProcessLookupError:
                pass
    return left
