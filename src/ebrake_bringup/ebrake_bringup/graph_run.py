"""One landing through the graph: its settings, the running graph its hooks see, its result, the error naming a node."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from rclpy.node import Node

from ebrake_bringup.completeness import TopicLoss
from ebrake_bringup.processes import NodeGroup, NodeProcess
from ebrake_controller.setpoint import POLICIES
from ebrake_msgs.msg import SimStatus
from ebrake_sim.actuator_presets import check_preset_name

MODES = ("lockstep", "wall_clock")
"""Values of ``GraphRunConfig.mode``: the simulator's."""


class NodeFailedError(RuntimeError):
    """A node of the graph exited with an error (or did not come up)."""

    def __init__(self, node: str, detail: str, log_tail: str = "") -> None:
        super().__init__(f"node {node!r} failed: {detail}" + (f"\n--- {node} log ---\n{log_tail}" if log_tail else ""))
        self.node = node
        self.detail = detail
        self.detected_at = time.monotonic()
        """``time.monotonic()`` when the failure was seen (stopping the other nodes comes after)."""


@dataclass(frozen=True)
class GraphRunConfig:
    """One landing through the graph.

    Parameters
    ----------
    scenario : str
        Scenario name (e.g. ``DSW``) or path of a scenario YAML.
    out_dir : Path
        Folder for the bag, the node logs and the report.
    policy : str
        Set-point policy of the controller, one of ``POLICIES``.
    actuator : str
        Brake actuator preset of the simulator (``ACTUATOR_PRESETS``); "" for the scenario file's,
        else the aircraft file's.
    seed : int
        Seed of the sensor noise and the MC-dropout sampling, >= 0.
    mode : str
        ``lockstep`` (deterministic) or ``wall_clock`` (real time).
    record : bool
        Record every topic into a rosbag2 under ``out_dir/bag``.
    sim_params, estimator_params, controller_params : dict
        Extra ROS parameters per node (override the YAML defaults).
    timeout : float
        Wall-clock bound on the whole run, s, > 0.
    startup_timeout : float
        Wall-clock bound on discovery of each connection, s, > 0.
    stall_timeout : float
        Wall seconds without a new /sim_status (one per 100 steps) after which the roll counts as
        stalled and the node holding it up is named, s, > 0.
    remaps : dict
        Extra topic remaps per node (``sim``, ``estimator``, ``controller``), as ``"/from:=/to"`` rules.
    hooks : tuple
        :class:`GraphHook` objects driven during the run.
    """

    scenario: str
    out_dir: Path
    policy: str = "mlp"
    actuator: str = ""
    seed: int = 0
    mode: str = "lockstep"
    record: bool = True
    sim_params: dict[str, object] = field(default_factory=dict)
    estimator_params: dict[str, object] = field(default_factory=dict)
    controller_params: dict[str, object] = field(default_factory=dict)
    timeout: float = 600.0
    startup_timeout: float = 30.0
    stall_timeout: float = 30.0
    remaps: dict[str, Sequence[str]] = field(default_factory=dict)
    hooks: tuple[GraphHook, ...] = ()

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"GraphRunConfig.policy must be one of {POLICIES}, got {self.policy!r}")
        if self.actuator:
            try:
                check_preset_name(self.actuator)
            except ValueError as exc:
                raise ValueError(f"GraphRunConfig.actuator: {exc}") from None
        if self.mode not in MODES:
            raise ValueError(f"GraphRunConfig.mode must be one of {MODES}, got {self.mode!r}")
        if self.seed < 0:
            raise ValueError(f"GraphRunConfig.seed must be >= 0, got {self.seed}")
        if not self.timeout > 0 or not self.startup_timeout > 0 or not self.stall_timeout > 0:
            raise ValueError("GraphRunConfig.timeout, .startup_timeout and .stall_timeout must be > 0 s")
        unknown = sorted(set(self.remaps) - {"sim", "estimator", "controller"})
        if unknown:
            raise ValueError(f"GraphRunConfig.remaps: unknown nodes {unknown}; use sim, estimator, controller")


@dataclass
class GraphRun:
    """What a :class:`GraphHook` sees of a running graph.

    Parameters
    ----------
    config : GraphRunConfig
        The run.
    group : NodeGroup
        The node processes (``recorder``, ``estimator``, ``controller``, ``sim``, and what hooks added).
    env : dict
        Environment of the run's processes (its private ROS domain).
    node : Node
        The orchestrator's own node, in the run's domain (spun by the orchestrator between polls).
    statuses : list of SimStatus
        The simulator's status messages so far (one per 100 steps).
    bag : Path or None
        The bag being recorded.
    expected_exits : set of int
        ``id()`` of the processes a hook stopped on purpose: their exit is not a failure.
    """

    config: GraphRunConfig
    group: NodeGroup
    env: dict[str, str]
    node: Node
    statuses: list[SimStatus]
    bag: Path | None
    expected_exits: set[int] = field(default_factory=set)

    @property
    def sim_time(self) -> float:
        """Sim time of the latest status, s (0 before the first)."""
        return self.statuses[-1].elapsed if self.statuses else 0.0

    def process(self, name: str) -> NodeProcess:
        """The latest started process labelled ``name``.

        Raises
        ------
        KeyError
            If there is none.
        """
        for proc in reversed(self.group.nodes):
            if proc.name == name:
                return proc
        raise KeyError(f"no process {name!r} in this run")

    def expect_exit(self, process: NodeProcess) -> None:
        """Mark ``process`` as stopped on purpose: its exit does not fail the run."""
        self.expected_exits.add(id(process))


class GraphHook(Protocol):
    """Something a run drives; every method is optional.

    ``before_sim(run)`` is called once the estimator and the controller are started and before the
    simulator is; ``poll(run)`` on every turn of the orchestrator's loop during the roll (about
    every 50 ms wall, or at each status); ``finish(run)`` once the roll ended or failed, before the
    nodes are stopped.
    """


@dataclass
class GraphRunResult:
    """What a graph run produced.

    Parameters
    ----------
    bag : Path or None
        The rosbag2 folder, if recorded.
    final_status : SimStatus or None
        The simulator's last status message (FINISHED at a normal end).
    wall_time : float
        Wall seconds from the first simulated step to the end of the roll, s.
    sim_time : float
        Simulated seconds of the roll, s.
    exit_codes : dict
        Exit status of every node process.
    missing : dict of str to TopicLoss
        Per topic of the simulator, the messages it published (its final status says how many) that
        the bag does not hold: how many and at which steps (empty: the bag holds the whole roll).
        ``str()`` of each is one line for a report.
    first_step_at : float or None
        ``time.monotonic()`` when the simulator's first status (step 0) arrived, s (None if none came).
    """

    bag: Path | None
    final_status: SimStatus | None
    wall_time: float
    sim_time: float
    exit_codes: dict[str, int | None]
    missing: dict[str, TopicLoss] = field(default_factory=dict)
    first_step_at: float | None = None

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second of the roll."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else float("nan")
