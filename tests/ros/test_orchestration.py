"""The orchestrator names the node that fails or stalls, at once, and the bag ends with the whole roll."""

from __future__ import annotations

import os
import signal
import time
from contextlib import suppress

from ebrake_tools.bag import acknowledged_counts
from ebrake_tools.orchestrator import GraphRunConfig, NodeFailedError, run_graph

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
