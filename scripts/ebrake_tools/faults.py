"""Fault injection into the real graph: an injector node between the nodes, hooks that kill, restart or
pause nodes and set bad parameters, the analysis of the run's bag, and the suite's scenarios.

Injector
    ``python -m ebrake_tools.faults --config FILE`` runs the node ``fault_injector``. For each
    injected topic the producer is remapped to ``/raw<topic>`` (``--ros-args -r``, through
    ``GraphRunConfig.remaps``) and the injector republishes to ``<topic>`` what it receives,
    with the :class:`FaultSpec` faults of that topic applied by plant step: drop (sensor
    loss), late (delivered ``lag`` steps later), reorder (pairs swapped), duplicate, replay
    (an older message again, out of order), value (a field set to NaN, inf, negative or
    absurd), stamp (shifted into the past or future), stamp_back (the stamp of ``lag`` steps
    earlier: time jumps back), step (the step shifted). It counts what it did per fault into a
    JSON summary. It subscribes to the simulator's topics only once its own outputs and
    upstream links are matched, so the lockstep start gate still means "everyone hears".

Hooks (:class:`ebrake_tools.orchestrator.GraphHook`)
    :class:`InjectorHook` starts the injector before the simulator; :class:`Actions` does what
    a :class:`Action` list says at given sim times: SIGKILL (or another signal) a node,
    restart it, pause it (SIGSTOP / SIGCONT: slow callbacks), set parameters through the
    node's parameter service.

Analysis
    :class:`RunData` reads a run's bag into per-step arrays (commands, modes, status strings,
    applied torque, estimates, the nodes' ``/diagnostics`` counters); :func:`bound_violation`
    checks that no command is NaN, negative or above min(pilot demand, actuator limit).

Scenarios
    :data:`SCENARIOS` maps a name to a function ``(out_dir) -> ScenarioResult`` that runs one
    graph with its faults and returns the measured figures; ``tests/ros/test_faults.py``
    asserts on them and ``scripts/run_faults.py`` prints them (docs/faults.md).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import signal
import sys
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

SCRIPTS = Path(__file__).resolve().parents[1]
RAW = "/raw"
SENSOR_TOPICS = ("/ground_speed", "/wheel_states")
INJECTABLE = ("/ground_speed", "/wheel_states", "/friction_estimate", "/brake_command")
PRODUCER = {
    "/ground_speed": "sim",
    "/wheel_states": "sim",
    "/friction_estimate": "estimator",
    "/brake_command": "controller",
}
KINDS = ("drop", "late", "reorder", "duplicate", "replay", "value", "stamp", "stamp_back", "step")
MODE_REGULATING, MODE_PILOT, MODE_FALLBACK, MODE_RELEASED = 0, 1, 2, 3
NO_COMMAND = -1


# --------------------------------------------------------------------------------------------
# Fault specifications


@dataclass(frozen=True)
class FaultSpec:
    """One fault on one topic, over the messages of plant steps ``start <= step < end``.

    Parameters
    ----------
    topic : str
        One of ``INJECTABLE``.
    kind : str
        One of ``KINDS`` (see the module docstring).
    start, end : int
        Window of message steps (``FrictionEstimate.step`` is the tick), end excluded.
    field : str
        ``value``: the field, e.g. ``speed``, ``angular_rate[0]``, ``optimal_slip``, ``torque[1]``, ``wheel``.
    value : float or int or str
        ``value``: the new value (``"nan"``, ``"inf"``, ``"-inf"`` allowed); ``stamp``: shift, s;
        ``step``: shift, steps.
    lag : int
        ``late``, ``replay``, ``stamp_back``: how many steps back or late.
    wheel : int
        ``/friction_estimate``: only this wheel's messages (-1: both).
    label : str
        Name of the fault in the injector's summary (default ``topic kind field@start``).
    """

    topic: str
    kind: str
    start: int
    end: int
    field: str = ""
    value: float | int | str = 0.0
    lag: int = 1
    wheel: int = -1
    label: str = ""

    def __post_init__(self) -> None:
        if self.topic not in INJECTABLE:
            raise ValueError(f"FaultSpec.topic must be one of {INJECTABLE}, got {self.topic!r}")
        if self.kind not in KINDS:
            raise ValueError(f"FaultSpec.kind must be one of {KINDS}, got {self.kind!r}")
        if not 0 <= self.start < self.end:
            raise ValueError(f"FaultSpec needs 0 <= start < end, got {self.start}, {self.end}")
        if self.kind == "value" and not self.field:
            raise ValueError("FaultSpec.field is required for kind 'value'")
        if self.lag < 1:
            raise ValueError(f"FaultSpec.lag must be >= 1, got {self.lag}")
        if not self.label:
            object.__setattr__(self, "label", f"{self.topic} {self.kind} {self.field}@{self.start}".replace("  ", " "))

    @property
    def number(self) -> float | int:
        """``value`` as a number (``"nan"`` and ``"inf"`` strings included)."""
        return float(self.value) if isinstance(self.value, str) else self.value

    def covers(self, step: int, wheel: int = -1) -> bool:
        """Whether the message of ``step`` (and ``wheel``, for estimates) is in this fault's window."""
        return self.start <= step < self.end and (self.wheel < 0 or wheel < 0 or wheel == self.wheel)


def value_fault(topic: str, step: int, field_name: str, value: float | int | str, wheel: int = -1) -> FaultSpec:
    """A one-message fault that sets ``field_name`` of the message of ``step`` to ``value``."""
    return FaultSpec(topic, "value", step, step + 1, field=field_name, value=value, wheel=wheel)


# --------------------------------------------------------------------------------------------
# The injector node (runs in its own process)


def _set_field(msg, path: str, value) -> None:
    name, _, index = path.partition("[")
    if index:
        getattr(msg, name)[int(index.rstrip("]"))] = value
    else:
        current = getattr(msg, name)
        setattr(msg, name, type(current)(value) if isinstance(current, int) and math.isfinite(value) else value)


def _shift_stamp(stamp, seconds: float) -> None:
    ns = max(0, stamp.sec * 1_000_000_000 + stamp.nanosec + round(seconds * 1e9))
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


def run_injector(config_path: Path, args: list[str] | None = None) -> int:
    """Run the injector node until SIGINT, SIGTERM or SIGHUP; returns the exit status (``ebrake_sim.shutdown``)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from ebrake_msgs.msg import BrakeCommand, FrictionEstimate, GroundSpeed, WheelStates
    from ebrake_sim.shutdown import run_node

    cfg = json.loads(Path(config_path).read_text())
    faults = [FaultSpec(**f) for f in cfg["faults"]]
    topics: dict[str, int] = cfg["topics"]  # injected topic -> subscribers to wait for on its output
    summary_path = Path(cfg["summary"])
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    types = {
        "/ground_speed": (GroundSpeed, qos),
        "/wheel_states": (WheelStates, qos),
        "/friction_estimate": (FrictionEstimate, latched),
        "/brake_command": (BrakeCommand, qos),
    }
    applied: Counter[str] = Counter()
    by_topic = {t: [f for f in faults if f.topic == t] for t in topics}
    looking_back = {t: [f for f in by_topic[t] if f.kind in ("replay", "stamp_back")] for t in topics}
    history: dict[tuple[str, int], deque] = {}
    held: dict[str, list[tuple[int, object]]] = {t: [] for t in topics}

    def write_summary() -> None:
        tmp = summary_path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"applied": dict(applied)}, indent=1))
        tmp.replace(summary_path)

    pubs: dict[str, object] = {}

    def handler(topic: str) -> Callable:
        def on_message(msg) -> None:
            step = msg.step
            wheel = getattr(msg, "wheel", -1) if topic == "/friction_estimate" else -1
            past = history.setdefault((topic, wheel), deque(maxlen=64))
            # Only replay and stamp_back look back; keep copies just around their windows.
            keep = any(f.start - f.lag - 1 <= step < f.end for f in looking_back[topic])
            original = copy.deepcopy(msg) if keep else None
            out = [msg]
            changed = False
            for fault in by_topic[topic]:
                if not (fault.start <= step < fault.end and fault.covers(step, wheel)):
                    continue
                kind = fault.kind
                if kind == "value":
                    _set_field(msg, fault.field, fault.number)
                elif kind == "stamp":
                    _shift_stamp(msg.header.stamp, float(fault.number))
                elif kind == "stamp_back":
                    older = next((m for m in past if m.step <= step - fault.lag), None)
                    if older is None:
                        continue
                    msg.header.stamp.sec, msg.header.stamp.nanosec = older.header.stamp.sec, older.header.stamp.nanosec
                elif kind == "step":
                    msg.step = step + int(fault.number)
                elif kind == "drop":
                    out = []
                elif kind == "late":
                    held[topic].append((step + fault.lag, msg))
                    out = []
                elif kind == "reorder":
                    if (step - fault.start) % 2 == 0:
                        held[topic].append((step + 1, msg))
                        out = []
                    else:
                        continue
                elif kind == "duplicate":
                    out = out + [msg]
                elif kind == "replay":
                    older = next((m for m in past if m.step <= step - fault.lag), None)
                    if older is None:
                        continue
                    out = out + [older]
                applied[fault.label] += 1
                changed = True
            if original is not None:
                past.appendleft(original)
            pub = pubs[topic]
            for m in out:
                pub.publish(m)
            queue = held[topic]
            if queue:
                due = [m for release, m in queue if release <= step]
                if due:
                    queue[:] = [(release, m) for release, m in queue if release > step]
                    for m in due:
                        pub.publish(m)
            if changed:
                write_summary()

        return on_message

    class InjectorNode(Node):
        """The injector's node; it owns its executor, released in ``destroy_node`` once the stop signals are quiet."""

        def __init__(self) -> None:
            super().__init__("fault_injector")
            self.spinner = SingleThreadedExecutor()
            self.spinner.add_node(self)

        def destroy_node(self) -> None:
            self.spinner.shutdown()
            super().destroy_node()

    def roll(node: InjectorNode) -> None:
        executor = node.spinner
        try:
            for topic in topics:
                if topic != "/brake_command":
                    pubs[topic] = node.create_publisher(types[topic][0], topic, types[topic][1])
            upstream = [
                node.create_subscription(types[t][0], RAW + t, handler(t), types[t][1])
                for t in topics
                if PRODUCER[t] != "sim"
            ]

            def ready() -> bool:
                outputs = all(pubs[t].get_subscription_count() >= n for t, n in topics.items() if t != "/brake_command")
                return outputs and all(sub.get_publisher_count() >= 1 for sub in upstream)

            deadline = time.monotonic() + 60.0
            while rclpy.ok() and not ready() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.02)
            if not ready():
                node.get_logger().warning("starting without every output and upstream matched")
            if "/brake_command" in topics:
                pubs["/brake_command"] = node.create_publisher(BrakeCommand, "/brake_command", qos)
            for topic in topics:
                if PRODUCER[topic] == "sim":
                    node.create_subscription(types[topic][0], RAW + topic, handler(topic), types[topic][1])
            node.get_logger().info(f"injecting {len(faults)} faults on {sorted(topics)}")
            executor.spin()
        finally:
            write_summary()

    write_summary()
    return run_node(InjectorNode, roll, "fault_injector", args)


# --------------------------------------------------------------------------------------------
# Hooks


class InjectorHook:
    """Starts the injector with ``faults`` before the simulator (use :func:`with_faults` to wire a run).

    Parameters
    ----------
    faults : list of FaultSpec
        What to inject.
    topics : tuple of str
        Topics routed through the injector (those of ``faults``, and both sensor topics if one is).
    """

    def __init__(self, faults: list[FaultSpec], topics: tuple[str, ...]) -> None:
        self.faults = list(faults)
        self.topics = topics
        self.summary_path: Path | None = None

    def before_sim(self, run) -> None:
        from ebrake_tools.processes import NodeProcess

        out = Path(run.config.out_dir) / "faults"
        out.mkdir(parents=True, exist_ok=True)
        recorded = run.bag is not None
        consumers = {"/ground_speed": 2, "/wheel_states": 2, "/friction_estimate": 1, "/brake_command": 1}
        config = {
            "faults": [asdict(f) for f in self.faults],
            "topics": {t: consumers[t] + recorded for t in self.topics},
            "summary": str(out / "injector_summary.json"),
        }
        self.summary_path = out / "injector_summary.json"
        path = out / "injector.json"
        path.write_text(json.dumps(config, indent=1))
        env = dict(run.env)
        env["PYTHONPATH"] = os.pathsep.join([str(SCRIPTS), *filter(None, [env.get("PYTHONPATH")])])
        argv = [sys.executable, "-m", "ebrake_tools.faults", "--config", str(path)]
        proc = NodeProcess("fault_injector", argv, env, run.group.log_dir / "fault_injector.log")
        run.group.add(proc.start())

    @property
    def applied(self) -> dict[str, int]:
        """Messages each fault (by label) acted on, from the injector's summary."""
        if self.summary_path is None or not self.summary_path.exists():
            return {}
        return json.loads(self.summary_path.read_text())["applied"]


def with_faults(config, faults: list[FaultSpec]):
    """``config`` (a GraphRunConfig) with the injector wired in: remaps, the sim's start gate, the hook.

    Returns
    -------
    tuple of (GraphRunConfig, InjectorHook)
    """
    topics = {f.topic for f in faults}
    if topics & set(SENSOR_TOPICS):
        topics |= set(SENSOR_TOPICS)
    topics_t = tuple(t for t in INJECTABLE if t in topics)
    remaps: dict[str, list[str]] = {name: list(rules) for name, rules in config.remaps.items()}
    for topic in topics_t:
        remaps.setdefault(PRODUCER[topic], []).append(f"{topic}:={RAW}{topic}")
    sim_params = dict(config.sim_params)
    if topics & set(SENSOR_TOPICS):
        sim_params.setdefault("min_subscribers", 1)  # the injector is the only reader of /raw/*
    hook = InjectorHook(faults, topics_t)
    return replace(config, remaps=remaps, sim_params=sim_params, hooks=(*config.hooks, hook)), hook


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
                from ebrake_tools.bag import acknowledged_counts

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


# --------------------------------------------------------------------------------------------
# Analysis of a run's bag


@dataclass
class RunData:
    """A fault run read back from its bag, by plant step.

    Attributes
    ----------
    steps : ndarray
        Plant steps with a ground truth, 0..K.
    dt : float
        Plant step, s.
    torque, pilot : ndarray
        First command received per step (K + 1, 2) N m and its pilot demand (K + 1,); NaN if none.
    mode : ndarray of int
        Its modes (K + 1, 2); -1 where no command.
    status : list of str
        Its status string ("" where none).
    applied : ndarray
        True applied brake torque (K + 1, 2), N m.
    estimates : list of tuple
        ``(step, wheel, status)`` of each /friction_estimate in receive order.
    diagnostics : dict
        Node entry name -> {key: value} of its latest ``/diagnostics`` message.
    sim_status : list
        The recorded /sim_status messages.
    received : ndarray
        Recorder's receive time of that first command per step (K + 1,), wall s since the epoch; NaN if none.
    """

    steps: np.ndarray
    dt: float
    torque: np.ndarray
    pilot: np.ndarray
    mode: np.ndarray
    status: list[str]
    applied: np.ndarray
    estimates: list[tuple[int, int, int]]
    diagnostics: dict[str, dict[str, str]]
    sim_status: list
    received: np.ndarray

    @classmethod
    def from_bag(cls, bag: Path) -> RunData:
        from ebrake_tools.bag import iter_messages

        truth: dict[int, tuple[float, float, float]] = {}
        commands: dict[int, object] = {}
        command_ns: dict[int, int] = {}
        estimates, statuses = [], []
        diagnostics: dict[str, dict[str, str]] = {}
        topics = ["/ground_truth", "/brake_command", "/friction_estimate", "/diagnostics", "/sim_status"]
        for topic, stamp, msg in iter_messages(bag, topics):
            if topic == "/ground_truth":
                t = msg.header.stamp
                truth[int(msg.step)] = (
                    t.sec + 1e-9 * t.nanosec,
                    float(msg.brake_torque[0]),
                    float(msg.brake_torque[1]),
                )
            elif topic == "/brake_command":
                commands.setdefault(int(msg.step), msg)
                command_ns.setdefault(int(msg.step), stamp)
            elif topic == "/friction_estimate":
                estimates.append((int(msg.step), int(msg.wheel), int(msg.status)))
            elif topic == "/diagnostics":
                for entry in msg.status:
                    diagnostics[entry.name] = {kv.key: kv.value for kv in entry.values}
            else:
                statuses.append(msg)
        n = max(truth) + 1 if truth else 0
        steps = np.arange(n)
        torque = np.full((n, 2), np.nan)
        pilot = np.full(n, np.nan)
        mode = np.full((n, 2), NO_COMMAND, dtype=int)
        status = [""] * n
        applied = np.full((n, 2), np.nan)
        times = np.full(n, np.nan)
        received = np.full(n, np.nan)
        for k, (t, left, right) in truth.items():
            applied[k] = (left, right)
            times[k] = t
        for k, msg in commands.items():
            if 0 <= k < n:
                torque[k] = np.asarray(msg.torque, dtype=float)
                pilot[k] = float(msg.pilot_demand)
                mode[k] = np.asarray(msg.mode, dtype=int)
                status[k] = str(msg.status)
                received[k] = command_ns[k] * 1e-9
        dt = float(np.median(np.diff(times))) if n > 2 else math.nan
        return cls(steps, dt, torque, pilot, mode, status, applied, estimates, diagnostics, statuses, received)

    def counter(self, node: str, key: str) -> int:
        """A ``/diagnostics`` counter of ``node`` (``controller``, ``estimator``, ``sim``), 0 if absent."""
        return int(self.diagnostics.get(f"{node}: inputs", {}).get(key, 0))

    def first(self, start: int, predicate: Callable[[int], bool], stop: int | None = None) -> int | None:
        """First step in [start, stop) for which ``predicate(step)`` holds, None if none."""
        for k in range(start, len(self.steps) if stop is None else min(stop, len(self.steps))):
            if predicate(k):
                return k
        return None

    def both(self, k: int, mode: int) -> bool:
        """Whether both wheels are in ``mode`` at step ``k``."""
        return bool(self.mode[k, 0] == mode and self.mode[k, 1] == mode)

    def ticks(self, wheel: int = 0) -> list[int]:
        """Estimator ticks received for ``wheel``, in receive order."""
        return [s for s, w, _ in self.estimates if w == wheel]


def pilot_profile():
    """The controller's configured pilot demand profile (controller.yaml): the independent yardstick."""
    from ebrake_controller.parameters import load_controller_config

    return load_controller_config().pilot


def max_actuator_torque() -> float:
    """The actuator's max_torque of the shipped aircraft file, N m."""
    from ebrake_sim.actuator import load_actuator

    return float(load_actuator().max_torque)


def bound_violation(data: RunData, skip: set[int] | frozenset = frozenset()) -> dict[str, float]:
    """How far the commands go outside [0, min(pilot demand, actuator max)] (0 when never), over answered steps.

    The pilot demand is recomputed from the configured profile at each step's time, not taken
    from the message; ``skip``: steps whose recorded command was altered on purpose downstream of
    the controller (faults on /brake_command).

    Returns
    -------
    dict
        ``nan_commands`` (count), ``above_cap`` (N m), ``below_zero`` (N m), ``applied_above_max`` (N m),
        ``answered`` (steps with a command).
    """
    pilot, tmax = pilot_profile(), max_actuator_torque()
    answered = [k for k in range(len(data.steps)) if data.mode[k, 0] != NO_COMMAND and k not in skip]
    nan_count, above, below = 0, 0.0, 0.0
    for k in answered:
        torque = data.torque[k]
        if not np.all(np.isfinite(torque)):
            nan_count += 1
            continue
        # The demand is recomputed at k dt; the controller's stamp-based time may differ in the last bits.
        cap = min(pilot.demand(k * data.dt), tmax) * (1.0 + 1e-12)
        above = max(above, float(np.max(torque)) - cap)
        below = max(below, -float(np.min(torque)))
    applied = data.applied[np.isfinite(data.applied).all(axis=1)]
    return {
        "nan_commands": nan_count,
        "above_cap": max(above, 0.0),
        "below_zero": max(below, 0.0),
        "applied_above_max": max(float(np.max(applied)) - tmax, 0.0) if len(applied) else 0.0,
        "answered": len(answered),
    }


def reference_commands(scenario: str, seed: int, max_time: float, policy: str = "mlp") -> np.ndarray:
    """Commands of the fault-free in-process closed loop for the same run, (K + 1, 2) N m."""
    from ebrake_controller.closed_loop import run_closed_loop
    from ebrake_controller.parameters import load_controller_config
    from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor
    from ebrake_sim.aircraft import load_aircraft
    from ebrake_sim.landing import LandingConfig

    pipeline = EstimatorPipeline(load_predictor(), load_aircraft())
    config = load_controller_config(policy=policy)
    result = run_closed_loop(scenario, config, pipeline, landing_config=LandingConfig(max_time=max_time), seed=seed)
    return result.landing.command


def log_lines(out_dir: Path, node: str, needle: str) -> list[str]:
    """Lines of a node's log (``out_dir/logs/<node>.log``) that contain ``needle``."""
    path = Path(out_dir) / "logs" / f"{node}.log"
    if not path.exists():
        return []
    return [line for line in path.read_text(errors="replace").splitlines() if needle in line]


# --------------------------------------------------------------------------------------------
# Scenarios


@dataclass
class ScenarioResult:
    """What one fault scenario measured.

    Attributes
    ----------
    name : str
        Scenario name (key of :data:`SCENARIOS`).
    figures : dict
        Measured figures, JSON-able (what docs/faults.md reports).
    data : RunData or None
        The run's bag, read back (None when the run had to fail).
    run : object
        The GraphRunResult (None when the run had to fail).
    extra : dict
        Scenario-specific objects (hooks, actions, the error) for the tests.
    wall_time : float
        Wall seconds the scenario took, s.
    """

    name: str
    figures: dict
    data: RunData | None = None
    run: object = None
    extra: dict = field(default_factory=dict)
    wall_time: float = 0.0


SCENARIO = "Dry"
SEED = 0


BOUNDED_LOCKSTEP_SIM = {"lockstep_timeout": 0.5}
BOUNDED_LOCKSTEP_CONTROLLER = {"input_wait": 0.25}
"""Bounded-wait lockstep of the fault scenarios, wall s. Strict lockstep (the default) waits for every input and
fails the run as stalled when one does not come, so a dropped or late message, a killed estimator or a paused
controller can only stop it; the scenarios that test how the graph rides through lost inputs opt in to bounded waits
(the controller answers without what did not come in ``input_wait``, the simulator holds the last valid command
after ``lockstep_timeout``), as the nodes did by default before. Such a run depends on the machine's load."""


def _config(out_dir: Path, bounded: bool = True, **kwargs):
    """The scenarios' graph run; ``bounded`` adds the bounded-wait lockstep parameters (the scenario's own win)."""
    from ebrake_tools.orchestrator import GraphRunConfig

    if bounded:
        kwargs["sim_params"] = {**BOUNDED_LOCKSTEP_SIM, **kwargs.get("sim_params", {})}
        kwargs["controller_params"] = {**BOUNDED_LOCKSTEP_CONTROLLER, **kwargs.get("controller_params", {})}
    return GraphRunConfig(scenario=SCENARIO, out_dir=Path(out_dir), policy="mlp", seed=SEED, **kwargs)


def _ms(steps: int | None, dt: float) -> float | None:
    return None if steps is None else round(steps * dt * 1e3, 3)


BOTH_LOSS = (800, 900)
"""Steps of the loss of both measurement topics: on /sim_status steps (every 100), so its missed steps are counted."""


def _measurement_faults() -> list[FaultSpec]:
    s, w = "/ground_speed", "/wheel_states"
    faults = [
        FaultSpec(w, "duplicate", 200, 210, label="wheel duplicate"),
        FaultSpec(s, "duplicate", 200, 210, label="speed duplicate"),
        FaultSpec(w, "replay", 220, 230, lag=3, label="wheel out of order"),
        FaultSpec(s, "reorder", 240, 250, label="speed reordered"),
        FaultSpec(w, "late", 260, 266, lag=1, label="wheel late"),
        FaultSpec(w, "drop", 300, 400, label="wheel loss"),
        FaultSpec(s, "drop", 500, 600, label="speed loss"),
        # Both at once: no measurement announces the steps, only /clock does.
        FaultSpec(w, "drop", *BOTH_LOSS, label="both loss /wheel_states"),
        FaultSpec(s, "drop", *BOTH_LOSS, label="both loss /ground_speed"),
    ]
    values = [
        (w, 700, "angular_rate[0]", "nan"),
        (w, 703, "angular_rate[0]", "inf"),
        (w, 706, "angular_rate[0]", -50.0),
        (w, 709, "angular_rate[0]", 1e300),
        (w, 712, "brake_torque[1]", "nan"),
        (w, 715, "brake_torque[1]", -1e4),
        (w, 718, "brake_torque[1]", 1e300),
        (s, 721, "speed", "nan"),
        (s, 724, "speed", "-inf"),
        (s, 727, "speed", -10.0),
        (s, 730, "speed", 1e300),
    ]
    faults += [value_fault(topic, k, name, v) for topic, k, name, v in values]
    faults += [
        FaultSpec(w, "stamp", 740, 741, value=1.0, label="wheel stamp +1 s (future)"),
        FaultSpec(w, "stamp", 743, 744, value=-0.5, label="wheel stamp -0.5 s (stale)"),
        FaultSpec(w, "stamp_back", 746, 747, lag=5, label="wheel stamp jumps back 5 ms"),
        FaultSpec(s, "stamp", 749, 750, value=1e6, label="speed stamp +1e6 s (future)"),
        FaultSpec(s, "step", 752, 753, value=10**9, label="speed step +1e9 (absurd)"),
    ]
    return faults


MEASUREMENT_MAX_TIME = 1.3
"""Leaves 400 ms after BOTH_LOSS: the wheels the pilot's demand locked spin up, the estimator refills its window."""


MEASUREMENT_INPUT_WAIT, MEASUREMENT_LOCKSTEP_TIMEOUT = 1.0, 2.0
"""Controller input_wait and simulator lockstep_timeout of this scenario, wall s (BOUNDED_LOCKSTEP: 0.25 and 0.5). Its
benign window is compared with the fault-free in-process loop to the last bit, which holds only while the
controller waits for every estimate: once an estimator tick took more than 0.25 s on a loaded 2-core CI machine,
the controller went on without it (as designed) and the graph left the reference. Each loss fault then costs one
wait of 1 s wall instead of 0.25 s; no wall time is asserted."""


def scenario_measurements(out_dir: Path) -> ScenarioResult:
    """Faults 2-4 on the sensor topics: loss, late, duplicate, out of order; bad values; bad stamps."""
    from ebrake_tools.orchestrator import run_graph

    started = time.monotonic()
    config, hook = with_faults(
        _config(
            out_dir,
            sim_params={"max_time": MEASUREMENT_MAX_TIME, "lockstep_timeout": MEASUREMENT_LOCKSTEP_TIMEOUT},
            controller_params={"input_wait": MEASUREMENT_INPUT_WAIT},
        ),
        _measurement_faults(),
    )
    run = run_graph(config)
    data = RunData.from_bag(run.bag)
    dt = data.dt
    mt = 0.02  # measurement_timeout of controller.yaml (hold before release)
    figures: dict = {"bounds": bound_violation(data), "injected": hook.applied}
    reference = reference_commands(SCENARIO, SEED, MEASUREMENT_MAX_TIME)
    benign = slice(0, 240)  # duplicates and out-of-order replays only
    figures["benign_worst_torque_error_Nm"] = float(np.nanmax(np.abs(data.torque[benign] - reference[benign])))
    for label, start, end in (("wheel loss", 300, 400), ("speed loss", 500, 600), ("both loss", *BOTH_LOSS)):
        released = data.first(start, lambda k: data.both(k, MODE_RELEASED), end)
        recovered = data.first(end, lambda k: data.mode[k, 0] != MODE_RELEASED and data.mode[k, 1] != MODE_RELEASED)
        at_pilot = [
            float(np.max(np.abs(data.torque[k] - data.pilot[k])))
            for k in range(released or end, end)
            if data.both(k, MODE_RELEASED)
        ]
        figures[label] = {
            "time_to_release_ms": _ms(None if released is None else released - start, dt),
            "release_bound_ms": round((mt + dt) * 1e3, 3),
            "worst_gap_to_pilot_demand_Nm": max(at_pilot) if at_pilot else None,
            "recovery_ms_after_data_returns": _ms(None if recovered is None else recovered - end, dt),
            "status_at_release": data.status[released] if released is not None else "",
        }
    figures["both loss"].update(_both_loss_figures(data, out_dir, hook.applied))
    held = {}
    for label, start, end in (("speed reordered", 240, 250), ("wheel late", 260, 266)):
        held[label] = {
            "released_steps": int(sum(data.mode[k, i] == MODE_RELEASED for k in range(start, end + 5) for i in (0, 1))),
            "holding_steps": int(sum("holding last command" in data.status[k] for k in range(start, end + 5))),
        }
    figures["held"] = held
    value_steps = [f.start for f in _measurement_faults() if f.kind in ("value", "stamp", "stamp_back", "step")]
    figures["value_faults"] = {
        "steps": len(value_steps),
        "released_steps": int(sum(data.mode[k, i] == MODE_RELEASED for k in value_steps for i in (0, 1))),
        "holding_steps": int(sum("holding last command" in data.status[k] for k in value_steps)),
        "noted_in_status": int(sum("input rejected at step" in data.status[k] for k in value_steps)),
    }
    keys = (
        "/wheel_states step",
        "/ground_speed step",
        "/wheel_states angular_rate[0]",
        "/wheel_states brake_torque[1]",
        "/ground_speed speed",
        "/wheel_states header.stamp",
        "/ground_speed header.stamp",
    )
    keys += tuple(f"{t} step ({why})" for t in SENSOR_TOPICS for why in ("duplicate", "out of order", "late"))
    figures["rejected"] = {
        node: {key: data.counter(node, f"rejected {key}") for key in keys} for node in ("controller", "estimator")
    }
    figures["timeouts"] = {
        topic: data.counter("controller", f"timeouts {topic}") for topic in ("/wheel_states", "/ground_speed")
    }
    figures["missed_steps"] = int(run.final_status.missed_steps)
    return ScenarioResult("measurements", figures, data, run, {"hook": hook}, time.monotonic() - started)


def _both_loss_figures(data: RunData, out_dir: Path, applied: dict[str, int]) -> dict:
    """What the simulator and the controller did while neither measurement topic came (``BOTH_LOSS``)."""
    start, end = BOTH_LOSS
    dt = data.dt
    missed = {int(s.step): int(s.missed_steps) for s in data.sim_status}
    regulating = data.first(end, lambda k: data.both(k, MODE_REGULATING))
    back = data.first(end, lambda k: data.mode[k, 0] != MODE_RELEASED and data.mode[k, 1] != MODE_RELEASED)
    outage = range(start, end)
    return {
        "dropped_steps": min(applied.get("both loss /wheel_states", 0), applied.get("both loss /ground_speed", 0)),
        # Status k is sent before step k is waited for: the difference counts the misses of steps start..end-1.
        "missed_steps_in_outage": missed[end] - missed[start] if start in missed and end in missed else None,
        "unanswered_steps_in_outage": int(sum(data.mode[k, 0] == NO_COMMAND for k in outage)),
        "answered_without_measurements": data.counter("controller", "answered without measurements"),
        "regulating_ms_after_data_returns": _ms(None if regulating is None else regulating - end, dt),
        # Steps released again once regulation was back (late returning data must be held, not released).
        "released_after_recovery": None
        if back is None
        else int(sum(MODE_RELEASED in data.mode[k] for k in range(back, len(data.steps)))),
        "first_lost_step_wall_ms": round((data.received[start] - data.received[start - 1]) * 1e3, 1),
        "outage_wall_s": round(data.received[end] - data.received[start], 3),
        "log_lines": len(log_lines(out_dir, "controller", "answered without measurements")),
    }


ESTIMATE_FAULTS = [
    # (tick, field or kind, value, expect fallback)
    (200, "optimal_slip", "nan", True),
    (230, "optimal_slip", "inf", True),
    (260, "optimal_slip", -0.1, True),
    (290, "optimal_slip", 1e300, True),
    (320, "sigma", "nan", True),
    (350, "normalized_sigma", -1.0, True),
    (380, "status", 99, True),
]


def _estimate_faults() -> tuple[list[FaultSpec], dict[int, str]]:
    e, c = "/friction_estimate", "/brake_command"
    faults = [value_fault(e, k, name, v, wheel=0) for k, name, v, _ in ESTIMATE_FAULTS]
    faults += [
        FaultSpec(e, "stamp", 410, 411, value=1.0, wheel=0, label="estimate stamp +1 s (future)"),
        FaultSpec(e, "stamp", 440, 441, value=-0.2, wheel=0, label="estimate stamp -0.2 s (stale)"),
        FaultSpec(e, "stamp_back", 470, 471, lag=30, wheel=0, label="estimate stamp jumps back 30 ms"),
        FaultSpec(e, "duplicate", 530, 531, label="estimate duplicate"),
        FaultSpec(e, "replay", 560, 561, lag=20, wheel=0, label="estimate out of order"),
        FaultSpec(e, "value", 590, 591, field="wheel", value=7, wheel=0, label="estimate wheel 7"),
        FaultSpec(e, "step", 620, 621, value=10**6, wheel=0, label="estimate step +1e6"),
    ]
    commands = {650: ("torque[0]", "nan"), 655: ("torque[0]", "inf"), 660: ("torque[1]", -5.0)}
    commands |= {665: ("torque[1]", 1e300), 670: ("torque[0]", 9000.0)}
    faults += [value_fault(c, k, name, v) for k, (name, v) in commands.items()]
    return faults, {k: name for k, (name, _) in commands.items()}


FALLBACK_TICKS = {k: name for k, name, _, _ in ESTIMATE_FAULTS} | {410: "header.stamp", 440: "header.stamp"}
FALLBACK_TICKS[470] = "header.stamp"
NO_FALLBACK_TICKS = {530: "duplicate", 560: "out of order", 590: "wheel", 620: "step"}
BAD_PARAMETERS = {
    "controller": [
        ("max_estimate_age", -1.0),
        ("pilot.torque", "lots"),
        ("fallback_setpoint", math.nan),
        ("policy", "yolo"),
        ("decimation", 5),
        ("sliding_mode.reaching_gain", math.inf),
        ("limits.max_speed", 1e9),
    ],
    "estimator": [("samples", 0), ("kind", 3), ("samples", 100), ("stale_time", math.nan)],
    "sim": [("rate_hz", 1e9), ("seed", "x"), ("scenario", "Wet"), ("max_time", -1.0)],
}
GOOD_PARAMETER = ("controller", "confidence_sigmas", 1.0)
ESTIMATE_MAX_TIME = 1.2
"""Sim seconds of the estimate-fault roll: the faults end at step 620; the rest leaves the parameter services
time to be discovered and to answer (and the nodes to publish the rejections) before the roll ends."""


def scenario_estimates(out_dir: Path) -> ScenarioResult:
    """Faults 3-5 on estimates and commands, and bad runtime parameters on all three nodes."""
    from ebrake_tools.orchestrator import run_graph

    started = time.monotonic()
    faults, command_faults = _estimate_faults()
    actions = [Action(0.1, "set_parameters", node, parameters=list(params)) for node, params in BAD_PARAMETERS.items()]
    actions.append(Action(0.1, "set_parameters", GOOD_PARAMETER[0], parameters=[GOOD_PARAMETER[1:]]))
    base = _config(out_dir, sim_params={"max_time": ESTIMATE_MAX_TIME}, hooks=(Actions(actions),))
    config, hook = with_faults(base, faults)
    run = run_graph(config)
    data = RunData.from_bag(run.bag)
    dt = data.dt
    figures: dict = {"bounds": bound_violation(data, skip=set(command_faults)), "injected": hook.applied}
    fallbacks = {}
    for tick, name in FALLBACK_TICKS.items():
        fell = data.first(tick, lambda k: data.mode[k, 0] == MODE_FALLBACK, tick + 10)
        back = data.first(tick + 1, lambda k: data.mode[k, 0] == MODE_REGULATING, tick + 30)
        fallbacks[f"{name}@{tick}"] = {
            "regulating_before": bool(data.mode[tick - 1, 0] == MODE_REGULATING),
            "time_to_fallback_ms": _ms(None if fell is None else fell - tick, dt),
            "right_wheel_mode": int(data.mode[tick, 1]),
            "status": data.status[fell] if fell is not None else "",
            "recovered_after_ms": _ms(None if back is None else back - tick, dt),
        }
    figures["fallback"] = fallbacks
    figures["no_fallback"] = {
        f"{what}@{tick}": int(sum(data.mode[k, 0] == MODE_FALLBACK for k in range(tick, tick + 10)))
        for tick, what in NO_FALLBACK_TICKS.items()
    }
    keys = ("optimal_slip", "sigma", "normalized_sigma", "status", "header.stamp", "step", "wheel")
    figures["rejected_estimates"] = {
        key: data.counter("controller", f"rejected /friction_estimate {key}") for key in keys
    }
    figures["commands"] = {
        "rejected_by_sim": int(run.final_status.rejected_commands),
        "injected": len(command_faults),
        "log_lines": {
            f"{name}@{k}": bool([line for line in log_lines(out_dir, "sim", f"/brake_command {name} =")])
            for k, name in command_faults.items()
        },
    }
    params = {}
    for action in actions:
        results = action.result.get("results", [])
        params[action.node if action.parameters != [GOOD_PARAMETER[1:]] else "good"] = results
    figures["parameters"] = params
    figures["parameter_counters"] = {
        node: sum(data.counter(node, f"rejected parameter {name}") for name in {n for n, _ in plist})
        for node, plist in BAD_PARAMETERS.items()
    }
    figures["missed_steps"] = int(run.final_status.missed_steps)
    return ScenarioResult(
        "estimates", figures, data, run, {"hook": hook, "actions": actions}, time.monotonic() - started
    )


RESTART_MAX_TIME = 10.0
"""Sim-time bound of the restart roll, s: long enough that the restarted process (1-4 s of wall time to import
torch and load the model, more on a loaded machine, while the roll goes on in fallback at RTF 1-2) is up before
the roll ends (a Dry roll in fallback stops by itself after about 6 s)."""
KILL_AT, RESTART_AT = 0.3, 0.4


def scenario_estimator_restart(out_dir: Path) -> ScenarioResult:
    """Fault 1: the estimator is SIGKILLed mid-roll and started again; the roll goes on in fallback."""
    from ebrake_tools.orchestrator import run_graph

    started = time.monotonic()
    actions = [Action(KILL_AT, "kill", "estimator"), Action(RESTART_AT, "restart", "estimator")]
    config = _config(out_dir, sim_params={"max_time": RESTART_MAX_TIME}, hooks=(Actions(actions),))
    run = run_graph(config)
    data = RunData.from_bag(run.bag)
    dt = data.dt
    ticks = sorted(set(data.ticks(0)))
    gaps = [(a, b) for a, b in zip(ticks, ticks[1:], strict=False) if b - a > 10]
    figures: dict = {"bounds": bound_violation(data), "missed_steps": int(run.final_status.missed_steps)}
    for key in ("last_tick_before_kill", "first_tick_after_restart", "time_to_fallback_ms", "outage_not_fallback"):
        figures[key] = None  # stays None if the run shows no outage (the test then says so)
    figures["recovery_ms_after_first_new_estimate"] = None
    if gaps:
        last, first_new = gaps[0]
        missing = last + 10
        fell = data.first(last + 1, lambda k: data.both(k, MODE_FALLBACK))
        back = data.first(first_new, lambda k: data.both(k, MODE_REGULATING))
        outage = range(fell or missing, first_new)
        figures.update(
            last_tick_before_kill=last,
            first_tick_after_restart=first_new,
            time_to_fallback_ms=_ms(None if fell is None else fell - missing, dt),
            fallback_after_last_estimate_ms=_ms(None if fell is None else fell - last, dt),
            status_at_fallback=data.status[fell] if fell is not None else "",
            outage_steps=len(outage),
            outage_not_fallback=int(sum(not data.both(k, MODE_FALLBACK) for k in outage)),
            outage_sim_s=round(len(outage) * dt, 3),
            recovery_ms_after_first_new_estimate=_ms(None if back is None else back - first_new, dt),
            end_reason=str(run.final_status.reason),
        )
    # How often the controller waited a tick out in full: once when the estimator died, then it stopped waiting.
    figures["estimate_timeouts"] = data.counter("controller", "timeouts /friction_estimate")
    figures["kill_sim_time"] = actions[0].result.get("sim_time")
    figures["restart_sim_time"] = actions[1].result.get("sim_time")
    figures["exit_codes"] = dict(run.exit_codes)
    figures["killed_exit_code"] = actions[0].process.returncode if actions[0].process else None
    figures["restarted_exit_code"] = actions[1].process.returncode if actions[1].process else None
    del figures["exit_codes"]["estimator"]  # both processes are labelled estimator: given apart above
    return ScenarioResult("estimator_restart", figures, data, run, {"actions": actions}, time.monotonic() - started)


PAUSE_AT, PAUSE_S, RECORDER_KILL_AT = 0.3, 1.0, 0.6
PAUSE_LOCKSTEP_TIMEOUT = 0.05
"""Short, so that the pause misses about PAUSE_S / PAUSE_LOCKSTEP_TIMEOUT = 20 steps in little wall time."""
PAUSE_MAX_TIME = 0.9


def scenario_delay_and_recorder(out_dir: Path) -> ScenarioResult:
    """Faults 6 and 7: the controller is stopped (slow callbacks) so steps are missed; the recorder is SIGKILLed."""
    from ebrake_tools.bag import read_bag
    from ebrake_tools.orchestrator import run_graph

    started = time.monotonic()
    actions = [
        Action(PAUSE_AT, "pause", "controller", duration=PAUSE_S),
        Action(RECORDER_KILL_AT, "kill", "recorder"),
    ]
    sim_params = {"max_time": PAUSE_MAX_TIME, "lockstep_timeout": PAUSE_LOCKSTEP_TIMEOUT}
    run = run_graph(_config(out_dir, sim_params=sim_params, hooks=(Actions(actions),)))
    bag = read_bag(run.bag)  # a killed recorder's bag must open as it is
    data = RunData.from_bag(run.bag)
    acknowledged = actions[1].result.get("acknowledged", {})
    counts = bag.counts
    truth_steps = bag["/ground_truth"]["step"] if "/ground_truth" in bag.topics else np.array([])
    statuses = {int(s.step): int(s.missed_steps) for s in data.sim_status}
    before = max((m for k, m in statuses.items() if k <= int(PAUSE_AT * 1000)), default=0)
    figures = {
        "bounds": bound_violation(data),
        "missed_steps": int(run.final_status.missed_steps),
        "missed_before_pause": before,
        "paused_wall_s": PAUSE_S,
        "lockstep_timeout_s": PAUSE_LOCKSTEP_TIMEOUT,
        "pause_sim_time": actions[0].result.get("sim_time"),
        "recorder_kill_sim_time": actions[1].result.get("sim_time"),
        "acknowledged_at_kill": acknowledged,
        "in_bag": counts,
        "lost_acknowledged": {t: max(0, n - counts.get(t, 0)) for t, n in acknowledged.items()},
        "ground_truth_contiguous": bool(len(truth_steps) and np.array_equal(truth_steps, np.arange(len(truth_steps)))),
        "end_reason": str(run.final_status.reason),
        "exit_codes": dict(run.exit_codes),
    }
    return ScenarioResult("delay_and_recorder", figures, data, run, {"actions": actions}, time.monotonic() - started)


def scenario_node_failure(out_dir: Path, node: str = "controller") -> ScenarioResult:
    """The orchestrator names a node that dies mid-roll (not a planned fault) and leaves no process behind."""
    import subprocess

    from ebrake_tools.orchestrator import NodeFailedError, run_graph

    started = time.monotonic()

    def children() -> set[int]:
        out = subprocess.run(["pgrep", "-P", str(os.getpid())], capture_output=True, text=True).stdout
        return {int(p) for p in out.split()}

    before = children()
    actions = [Action(0.2, "kill", node, tolerate=False)]
    error: NodeFailedError | None = None
    try:
        run_graph(_config(out_dir, bounded=False, sim_params={"max_time": 2.0}, hooks=(Actions(actions),)))
    except NodeFailedError as exc:
        error = exc
    killed_wall = actions[0].result.get("wall")
    figures = {
        "failed_node": error.node if error else None,
        "message": str(error).splitlines()[0] if error else "",
        "left_behind": sorted(children() - before),
        "wall_s_from_kill_to_return": round(time.monotonic() - killed_wall, 2) if killed_wall else None,
    }
    return ScenarioResult("node_failure", figures, None, None, {"error": error}, time.monotonic() - started)


SCENARIOS: dict[str, Callable[[Path], ScenarioResult]] = {
    "estimator_restart": scenario_estimator_restart,
    "measurements": scenario_measurements,
    "estimates": scenario_estimates,
    "delay_and_recorder": scenario_delay_and_recorder,
    "node_failure": scenario_node_failure,
}


def main(argv: list[str] | None = None) -> int:
    """``python -m ebrake_tools.faults --config FILE [--ros-args ...]``: run the injector node."""
    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(description="fault injector node (see ebrake_tools.faults)")
    parser.add_argument("--config", type=Path, required=True, help="injector JSON written by InjectorHook")
    from rclpy.utilities import remove_ros_args

    args = parser.parse_args(remove_ros_args(argv)[1:])
    return run_injector(args.config, argv)


if __name__ == "__main__":
    sys.exit(main())
