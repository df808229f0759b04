"""The orchestrator names the node that fails or stalls, at once, and the bag ends with the whole roll."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from contextlib import suppress
from pathlib import Path

from ebrake_tools.bag import acknowledged_counts
from ebrake_tools.orchestrator import GraphRunConfig, NodeFailedError, run_graph
from ebrake_tools.processes import wait_until
from ebrake_tools.signal_cycles import RUN_LANDING

SHORT_ROLL = {"max_time": 0.6}
"""Sim parameters of a short roll (600 steps at 1 kHz)."""


class _KillBeforeSim:
    """SIGKILLs the controller once it is started and before the simulator is; remembers when."""

    killed_at: float | None = None

    def before_sim(self, run) -> None:
        os.killpg(run.process("controller").process.pid, signal.SIGKILL)
        self.killed_at = time.monotonic()


def test_a_node_that_dies_during_start_up_is_named_within_2_s(tmp_path):
    hook = _KillBeforeSim()
    config = GraphRunConfig(scenario="Dry", out_dir=tmp_path, policy="fixed", sim_params=SHORT_ROLL, hooks=(hook,))
    try:
        run_graph(config)
    except NodeFailedError as exc:
        named_after = exc.detected_at - hook.killed_at
        assert exc.node == "controller", str(exc)
    else:
        raise AssertionError("the run did not fail")
    assert named_after < 2.0, named_after


class _StopController:
    """SIGSTOPs the controller on the first poll after step 200 (a hung node); SIGCONT at the end."""

    pid: int | None = None
    stopped_at = 0.0

    def poll(self, run) -> None:
        if self.pid is None and run.statuses and run.statuses[-1].step >= 200:
            self.pid = run.process("controller").process.pid
            os.killpg(self.pid, signal.SIGSTOP)
            self.stopped_at = time.monotonic()

    def finish(self, run) -> None:
        if self.pid is not None:
            os.killpg(self.pid, signal.SIGCONT)


def test_a_stalled_node_is_named_within_the_stall_timeout(tmp_path):
    hook = _StopController()
    config = GraphRunConfig(
        scenario="Dry",
        out_dir=tmp_path,
        policy="fixed",
        sim_params={"max_time": 5.0, "lockstep_timeout": 5.0},
        stall_timeout=3.0,
        hooks=(hook,),
    )
    try:
        run_graph(config)
    except NodeFailedError as exc:
        assert exc.node == "controller" and "stopped" in str(exc), str(exc)
        assert exc.detected_at - hook.stopped_at < config.stall_timeout + 3.0
    else:
        raise AssertionError("the stalled run did not fail")


class _PauseRecorderAtTheEnd:
    """SIGSTOPs the recorder for ``pause`` wall s once the roll is within ``ahead`` steps of its end."""

    def __init__(self, last_step: int, ahead: int, pause: float) -> None:
        self.last_step, self.ahead, self.pause = last_step, ahead, pause
        self.resume_at: float | None = None
        self.pid: int | None = None

    def poll(self, run) -> None:
        if self.pid is None and run.statuses and run.statuses[-1].step >= self.last_step - self.ahead:
            self.pid = run.process("recorder").process.pid
            os.killpg(self.pid, signal.SIGSTOP)
            self.resume_at = time.monotonic() + self.pause
        if self.resume_at is not None and time.monotonic() >= self.resume_at:
            os.killpg(self.pid, signal.SIGCONT)
            self.resume_at = None

    def finish(self, run) -> None:
        if self.pid is not None:
            with suppress(ProcessLookupError):  # already stopped with the others
                os.killpg(self.pid, signal.SIGCONT)


def test_the_bag_ends_with_every_step_when_the_recorder_is_behind_at_the_end(tmp_path):
    """The simulator waits (bounded) for every reliable reader of its data topics, not only /sim_status.

    400 steps of 3 topics overflow what the paused reader's shared-memory port queues: the rest must be
    resent from the writers' histories, which needs the simulator's process alive.
    """
    hook = _PauseRecorderAtTheEnd(last_step=600, ahead=400, pause=2.5)
    run = run_graph(
        GraphRunConfig(scenario="Dry", out_dir=tmp_path, policy="fixed", sim_params=SHORT_ROLL, hooks=(hook,))
    )
    assert hook.pid is not None, "the pause never happened"
    assert run.missing == {}, run.missing
    counts = acknowledged_counts(run.bag)
    assert all(counts[t] == run.final_status.step + 1 for t in ("/ground_truth", "/wheel_states")), counts


def _pid_of(executable: str, log_dir: Path) -> int | None:
    """The running process of ``executable`` whose output goes to a log under ``log_dir``."""
    for proc_dir in Path("/proc").iterdir():
        if not proc_dir.name.isdigit():
            continue
        try:
            cmdline = (proc_dir / "cmdline").read_bytes().decode(errors="replace")
            logs = {os.readlink(fd) for fd in (proc_dir / "fd").iterdir()}
        except OSError:
            continue
        if executable in cmdline and any(t.startswith(str(log_dir.resolve())) for t in logs):
            return int(proc_dir.name)
    return None


def test_a_run_that_fails_mid_roll_still_gets_its_report(tmp_path):
    out = tmp_path / "run"
    argv = [sys.executable, str(RUN_LANDING), "--scenario", "Dry", "--policy", "fixed", "--out", str(out)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:

        def rolling() -> bool:
            bag = out / "bag"
            return (bag / "metadata.yaml").exists() and acknowledged_counts(bag).get("/ground_truth", 0) > 200

        assert wait_until(lambda: rolling() or proc.poll() is not None, 180.0)
        pid = _pid_of("controller_node", out / "logs")
        if pid is None:
            proc.kill()
            raise AssertionError(f"no controller to kill mid-roll: {proc.communicate()[1][-3000:]}")
        os.kill(pid, signal.SIGKILL)
        _, stderr = proc.communicate(timeout=180)
    finally:
        proc.kill()
    assert proc.returncode == 1, stderr[-2000:]
    assert "node 'controller' failed" in stderr
    assert (out / "report.md").exists(), stderr[-3000:]
    report = (out / "report.md").read_text()
    assert "failed" in report and "controller" in report
