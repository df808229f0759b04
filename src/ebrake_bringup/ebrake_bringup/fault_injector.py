"""Fault injection into the real graph: an injector node between the nodes, and the hook that starts it.

``python -m ebrake_bringup.fault_injector --config FILE`` runs the node ``fault_injector``. For each
injected topic the producer is remapped to ``/raw<topic>`` (``--ros-args -r``, through
``GraphRunConfig.remaps``) and the injector republishes to ``<topic>`` what it receives, with the
:class:`FaultSpec` faults of that topic applied by plant step: drop (sensor loss), late (delivered
``lag`` steps later), reorder (pairs swapped), duplicate, replay (an older message again, out of
order), value (a field set to NaN, inf, negative or absurd), stamp (shifted into the past or
future), stamp_back (the stamp of ``lag`` steps earlier: time jumps back), step (the step shifted).
It counts what it did per fault into a JSON summary. It subscribes to the simulator's topics only
once its own outputs and upstream links are matched, so the lockstep start gate still means
"everyone hears". :class:`InjectorHook` (an ``ebrake_bringup.graph_run.GraphHook``) starts it
before the simulator; :func:`with_faults` wires it into a run's configuration.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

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
    """Run the injector node until SIGINT, SIGTERM or SIGHUP; returns the exit status (as ``run_node``)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from ebrake_common.ros.shutdown import run_node
    from ebrake_msgs.msg import BrakeCommand, FrictionEstimate, GroundSpeed, WheelStates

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
        from ebrake_bringup.processes import NodeProcess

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
        argv = [sys.executable, "-m", "ebrake_bringup.fault_injector", "--config", str(path)]
        proc = NodeProcess("fault_injector", argv, run.env, run.group.log_dir / "fault_injector.log")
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


def main(argv: list[str] | None = None) -> int:
    """``python -m ebrake_bringup.fault_injector --config FILE [--ros-args ...]``: run the injector node."""
    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(description="fault injector node (see ebrake_bringup.fault_injector)")
    parser.add_argument("--config", type=Path, required=True, help="injector JSON written by InjectorHook")
    from rclpy.utilities import remove_ros_args

    args = parser.parse_args(remove_ros_args(argv)[1:])
    return run_injector(args.config, argv)


if __name__ == "__main__":
    sys.exit(main())
