"""The orchestrator names the node that fails or stalls, at once, and the bag ends with the whole roll."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import suppress
from pathlib import Path

import numpy as np

from ebrake_bringup.bag import acknowledged_counts, read_bag
from ebrake_bringup.graph_run import GraphRunConfig, NodeFailedError
from ebrake_bringup.orchestrator import run_graph
from ebrake_bringup.processes import wait_until
from ebrake_bringup.signal_cycles import RUN_LANDING

SHORT_ROLL = {"max_time": 0.6}
"""Sim parameters of a short roll (600 steps at 1 kHz)."""
PER_STEP_TOPICS = ("/ground_speed", "/wheel_states", "/ground_truth")
"""The simulator's topics with one message per step 0..K."""
SPARSE_TOPICS = ("/clock", "/sim_status")
"""The simulator's topics with one message every few steps, and one at the last step K."""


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
    """SIGSTOPs the recorder for ``pause`` wall s once the roll is within ``ahead`` steps of its end.

    The SIGCONT comes from a timer, not from the orchestrator's polls: those end with the roll, and a
    recorder still stopped then would only show as a failed shutdown, not as what its bag lacks.
    """

    def __init__(self, last_step: int, ahead: int, pause: float) -> None:
        self.last_step, self.ahead, self.pause = last_step, ahead, pause
        self.pid: int | None = None
        self._timer: threading.Timer | None = None

    def poll(self, run) -> None:
        if self.pid is None and run.statuses and run.statuses[-1].step >= self.last_step - self.ahead:
            self.pid = run.process("recorder").process.pid
            os.killpg(self.pid, signal.SIGSTOP)
            self._timer = threading.Timer(self.pause, self._resume)
            self._timer.start()

    def _resume(self) -> None:
        with suppress(ProcessLookupError):  # already stopped with the others
            os.killpg(self.pid, signal.SIGCONT)

    def finish(self, run) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._resume()


def test_the_bag_ends_with_every_step_when_the_recorder_is_behind_at_the_end(tmp_path):
    """The simulator waits (bounded) for every reliable reader of its data topics, not only /sim_status.

    400 steps of 3 topics overflow what the paused reader's shared-memory port queues: the rest must be
    resent from the writers' histories, which needs the simulator's process alive. With the old
    handshake (/sim_status only, 0.5 s) the bag lacked the last 399 steps of each per-step topic.
    """
    hook = _PauseRecorderAtTheEnd(last_step=600, ahead=400, pause=2.5)
    run = run_graph(
        GraphRunConfig(scenario="Dry", out_dir=tmp_path, policy="fixed", sim_params=SHORT_ROLL, hooks=(hook,))
    )
    assert hook.pid is not None, "the pause never happened"
    assert run.missing == {}, run.missing
    last = int(run.final_status.step)
    published = dict(zip(run.final_status.topics, run.final_status.published, strict=True))
    assert set(published) == {*PER_STEP_TOPICS, *SPARSE_TOPICS}
    bag = read_bag(run.bag, published)
    for topic in PER_STEP_TOPICS:
        # Every step 0..K once, in order: what the simulator published, counted by the plant's steps, not by it.
        assert published[topic] == last + 1, (topic, published[topic], last)
        np.testing.assert_array_equal(bag[topic]["step"], np.arange(last + 1), err_msg=topic)
    assert bag.counts["/sim_status"] == published["/sim_status"] and bag["/sim_status"]["step"][-1] == last
    assert bag.counts["/clock"] == published["/clock"], (bag.counts, published)


class _KillRecorder:
    """SIGKILLs the recorder (an expected exit) on the first poll after the roll passed ``step``."""

    def __init__(self, step: int) -> None:
        self.step = step
        self.killed = False

    def poll(self, run) -> None:
        if not self.killed and run.statuses and run.statuses[-1].step >= self.step:
            recorder = run.process("recorder")
            run.expect_exit(recorder)
            os.killpg(recorder.process.pid, signal.SIGKILL)
            self.killed = True


def test_a_recorder_killed_before_the_end_is_reported_by_topic_count_and_steps(tmp_path, capsys):
    """A real loss is not a pass: every topic of the simulator is named, with the count and the steps lost."""
    hook = _KillRecorder(step=300)
    # The killed reader stays matched until its lease ends: a short linger keeps the test short.
    sim_params = {**SHORT_ROLL, "end_ack_timeout": 1.0}
    run = run_graph(
        GraphRunConfig(scenario="Dry", out_dir=tmp_path, policy="fixed", sim_params=sim_params, hooks=(hook,))
    )
    assert hook.killed, "the kill never happened"
    last = int(run.final_status.step)
    assert set(run.missing) == {*PER_STEP_TOPICS, *SPARSE_TOPICS}, run.missing  # the end of each is lost
    bag = read_bag(run.bag, PER_STEP_TOPICS)  # what the killed recorder left, recovered
    for topic in PER_STEP_TOPICS:
        # A bag killed inside its first commit holds no topic at all (issue 11 item 20): nothing kept.
        held = bag[topic]["step"].astype(int) if topic in bag.topics else np.array([], dtype=int)
        kept = len(held)
        # The bag holds the roll up to its last commit before the kill, and nothing after. Under load that may
        # be nothing (a full-suite run killed it at step 300 inside its first commit: issue 11 item 20).
        np.testing.assert_array_equal(held, np.arange(kept), err_msg=topic)
        assert 0 <= kept < last + 1, (topic, kept)
        loss = run.missing[topic]
        assert (loss.published, loss.missing, loss.steps) == (last + 1, last + 1 - kept, ((kept, last),)), loss
    for topic in SPARSE_TOPICS:
        loss = run.missing[topic]
        assert loss.missing > 0 and loss.steps[-1][1] == last, loss  # the final message is among the lost
    err = capsys.readouterr().err
    assert all(str(loss) in err for loss in run.missing.values()), err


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
