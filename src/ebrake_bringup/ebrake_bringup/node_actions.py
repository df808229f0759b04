"""Graph hooks that act on nodes at given sim times: SIGKILL (or another signal), restart, pause
(SIGSTOP / SIGCONT: slow callbacks) and set parameters through the node's parameter service."""

from __future__ import annotations

import os
import signal
import time
from collections import Counter
from dataclasses import dataclass, field


@dataclass
class Action:
    """Something :class:`Actions` does to a node once the sim time reaches ``at``.

    Parameters
    ----------
    at : float
        Sim time, s (checked on each status, i.e. every 100 steps).
    kind : str
        ``kill`` (send ``sig``), ``restart`` (start the node's command line again),
        ``pause`` (SIGSTOP, SIGCONT after ``duration`` wall s) or ``set_parameters``.
    node : str
        Process label: ``sim``, ``estimator``, ``controller``, ``recorder``.
    sig : int
        ``kill``: the signal.
    tolerate : bool
        ``kill``: the node's exit is expected (the run goes on); False lets the orchestrator fail.
    duration : float
        ``pause``: wall seconds stopped.
    parameters : list of (name, value)
        ``set_parameters``: values (Python type decides the ROS type: float, int, str, bool).
    result : dict
        Filled in: sim time and wall time it fired, and per kind what came back.
    """

    at: float
    kind: str
    node: str
    sig: int = signal.SIGKILL
    tolerate: bool = True
    duration: float = 0.0
    parameters: list[tuple[str, object]] = field(default_factory=list)
    result: dict = field(default_factory=dict)
    process: object = field(default=None, repr=False)
    """The process acted on (``kill``, ``pause``) or started (``restart``)."""


class Actions:
    """A hook that runs :class:`Action` objects in order of ``at``."""

    def __init__(self, actions: list[Action]) -> None:
        self.actions = sorted(actions, key=lambda a: a.at)
        self._paused: list[tuple[float, int, Action]] = []
        self._pending_params: list[tuple[Action, object, object]] = []
        self._restarts = Counter()

    def poll(self, run) -> None:
        now = time.monotonic()
        for until, pid, action in list(self._paused):
            if now >= until:
                _signal_group(pid, signal.SIGCONT)
                action.result["resumed_sim_time"] = run.sim_time
                self._paused.remove((until, pid, action))
        for action, client, future in list(self._pending_params):
            if future is None:
                if client.services_are_ready():
                    future = client.set_parameters([_parameter(n, v) for n, v in action.parameters])
                    self._pending_params.remove((action, client, None))
                    self._pending_params.append((action, client, future))
                continue
            if future.done():
                response = future.result()
                action.result["results"] = [
                    {"name": n, "value": v, "successful": r.successful, "reason": r.reason}
                    for (n, v), r in zip(action.parameters, response.results, strict=True)
                ]
                action.result["answered_sim_time"] = run.sim_time
                self._pending_params.remove((action, client, future))
        for action in self.actions:
            if action.result or run.sim_time < action.at:
                continue
            self._fire(run, action)

    def _fire(self, run, action: Action) -> None:
        action.result.update(sim_time=run.sim_time, wall=time.monotonic())
        if action.kind == "set_parameters":
            from rclpy.parameter_client import AsyncParameterClient

            client = AsyncParameterClient(run.node, f"/{action.node}")
            self._pending_params.append((action, client, None))
            return
        proc = action.process = run.process(action.node)
        if action.kind == "kill":
            if action.node == "recorder" and run.bag is not None:
                from ebrake_bringup.bag import acknowledged_counts

                action.result["acknowledged"] = acknowledged_counts(run.bag)
            if action.tolerate:
                run.expect_exit(proc)
            _signal_group(proc.process.pid, action.sig)
        elif action.kind == "restart":
            self._restarts[action.node] += 1
            log = run.group.log_dir / f"{action.node}-restart{self._restarts[action.node]}.log"
            action.process = run.group.add(proc.restarted(log).start())
        elif action.kind == "pause":
            _signal_group(proc.process.pid, signal.SIGSTOP)
            self._paused.append((time.monotonic() + action.duration, proc.process.pid, action))
        else:
            raise ValueError(f"unknown action kind {action.kind!r}")

    def finish(self, run) -> None:
        for _, pid, _ in self._paused:
            _signal_group(pid, signal.SIGCONT)
        self._paused.clear()


def _signal_group(pid: int, sig: int) -> None:
    try:
        os.killpg(pid, sig)
    except ProcessLookupError:
        pass


def _parameter(name: str, value: object):
    from rclpy.parameter import Parameter

    return Parameter(name, value=value)
