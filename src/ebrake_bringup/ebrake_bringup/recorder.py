"""Record ROS topics into a rosbag2 bag: raw (serialized CDR) subscriptions, written with rosbags.

The ROS side of recording: discovering topics, subscribing with a QoS that matches what the
publishers offer, taking the serialized messages without an executor (one rcl wait set over
every subscription, :class:`ebrake_bringup.raw_waiter.RawSubscriptionWaiter`) and writing them in
batches (:class:`ebrake_bringup.bag_batch.BatchWriter`). The command line is :mod:`ebrake_bringup.commands.record`.

Acknowledged messages: with the sqlite3 storage the recorder writes what it took in one
transaction per ``commit_period``, commits it and then rewrites ``metadata.yaml``; a message
counts as *acknowledged* once a ``metadata.yaml`` on disk counts it. Such a message survives
the recorder being killed at any later moment (it is committed, and SQLite's default
``synchronous=FULL`` has fsynced it, so it survives a power loss too). The recorder prints
``acknowledged <N> messages`` lines as the count grows. With MCAP nothing is acknowledged
before the clean stop writes the file's summary; until then it prints ``written <N> messages``
(handed to the storage, not durable).
"""

from __future__ import annotations

import importlib
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import rclpy
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rclpy.event_handler import SubscriptionEventCallbacks, UnsupportedEventTypeError
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.typesys import TypesysError

from ebrake_bringup.bag import make_typestore, types_from_msg_dir
from ebrake_bringup.processes import NodeProcess
from ebrake_bringup.raw_waiter import RawSubscriptionWaiter
from ebrake_bringup.recorder_bag import BagStatus, RecorderBag
from ebrake_bringup.recorder_config import RecorderConfig

RECORD_SCRIPT = Path(__file__).resolve().with_name("commands") / "record.py"
"""The ``record`` command (``ros2 run ebrake_bringup record``, ``scripts/record.py``), run as a script."""


# --------------------------------------------------------------------------------------------
# QoS


def subscription_qos(publishers: Sequence[TopicEndpointInfo], depth: int) -> QoSProfile:
    """QoS that matches every publisher, reliable and durable where all of them are.

    A reliable subscription would not match a best-effort publisher, so reliability (and
    transient-local durability) is only requested when every publisher offers it, the rule of
    ``ros2 bag record`` and ``ros2 topic echo``. With no publisher known: reliable, volatile.
    """
    reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    latched = bool(publishers) and all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def _qos_time(duration: Any) -> QosTime:
    sec, nsec = divmod(duration.nanoseconds, 1_000_000_000)
    return QosTime(sec, nsec)


def offered_qos(publisher: TopicEndpointInfo) -> Qos:
    """A publisher's QoS as rosbag2 stores it in ``offered_qos_profiles``."""
    q = publisher.qos_profile
    return Qos(
        history=QosHistory[q.history.name],
        depth=q.depth,
        reliability=QosReliability[q.reliability.name],
        durability=QosDurability[q.durability.name],
        deadline=_qos_time(q.deadline),
        lifespan=_qos_time(q.lifespan),
        liveliness=QosLiveliness[q.liveliness.name],
        liveliness_lease_duration=_qos_time(q.liveliness_lease_duration),
        avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions,
    )


def message_class(msgtype: str) -> type:
    """The Python class of ``pkg/msg/Type``.

    Raises
    ------
    ImportError
        If the package or the type is not installed.
    """
    package, _, name = msgtype.split("/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except AttributeError:
        raise ImportError(f"no message type {msgtype}") from None


# --------------------------------------------------------------------------------------------
# The recorder


def _say(line: str) -> None:
    print(line, flush=True)


def _taken_by_the_waiter(_message: bytes) -> None:
    """Callback that rclpy requires of a subscription; no executor runs the recorder's node."""


class Recorder:
    """Records topics of the ROS graph into a rosbag2 bag.

    Call ``rclpy.init()`` first. Use as a context manager (or :meth:`start` / :meth:`close`)
    and drive it with :meth:`run` or :meth:`spin_once`::

        with Recorder(RecorderConfig(out=Path("run1"))) as recorder:
            recorder.run(stop_event)

    No executor: one rcl wait set covers every subscription (:class:`RawSubscriptionWaiter`),
    each wake-up takes every message waiting, and the taken messages are written in one
    transaction per commit period.

    Parameters
    ----------
    config : RecorderConfig
        What and how to record.
    say : callable, optional
        Receives the status lines (``recording N topics: ...``, ``acknowledged N messages``,
        ``stopped: ...``); prints them to stdout by default.
    """

    def __init__(self, config: RecorderConfig, say: Callable[[str], None] = _say) -> None:
        self.config = config
        self.say = say
        self.lost: Counter[str] = Counter()
        self._wanted = {t.name for t in config.topics}
        self._typestore = make_typestore()
        self._subscriptions: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._bag = RecorderBag(config, say)
        self._node: Node | None = None
        self._waiter: RawSubscriptionWaiter | None = None
        self._next_scan = 0.0

    # -- lifecycle

    def start(self) -> Recorder:
        """Open the bag, create the node, subscribe to the typed topics and scan the graph.

        Raises
        ------
        FileExistsError
            If the bag directory exists (a recording never overwrites one).
        RuntimeError
            If the bag cannot be created (read-only folder, ...).
        """
        if self.config.out.exists():
            raise FileExistsError(f"{self.config.out} exists; a recording never overwrites a bag")
        self._bag.open()
        self._node = rclpy.create_node(self.config.node_name, start_parameter_services=False)
        self._waiter = RawSubscriptionWaiter(self._node.context)
        self._add_topics([(t.name, t.msgtype) for t in self.config.topics if t.msgtype])
        self._scan()
        if not self._subscriptions:  # the start is announced even before the first topic shows up
            self.say("recording 0 topics")
        return self

    def close(self, raise_error: bool = True) -> None:
        """Stop receiving, write what was received, close the bag and the node.

        Raises
        ------
        RuntimeError
            If writing the bag failed and ``raise_error``.
        """
        if self._node is not None:
            # What DDS delivered before the stop still goes into the bag.
            self._waiter.take_all(self._bag.rows)
            for subscription in self._subscriptions.values():
                self._node.destroy_subscription(subscription)
            self._node.destroy_node()
            self._node = None
        try:
            self._bag.close()
        except RuntimeError:
            if raise_error:
                raise
            return
        total = sum(self._bag.status.acknowledged.values())
        lost = f", {sum(self.lost.values())} reported lost by DDS" if self.lost else ""
        self.say(
            f"stopped: {total} messages on {len(self._bag.status.acknowledged)} topics in {self.config.out}"
            f" ({sum(self.received.values())} received{lost})"
        )

    def __enter__(self) -> Recorder:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        # An exception already on its way (often the writer's failure itself) is not masked.
        self.close(raise_error=exc_type is None)

    # -- driving

    def spin_once(self, timeout: float = 0.05) -> None:
        """Wait up to ``timeout`` wall seconds (s) for messages, take all of them, commit and rescan when due.

        Raises
        ------
        RuntimeError
            If writing the bag failed (disk full, ...).
        """
        bag = self._bag
        if bag.error is not None:
            raise RuntimeError(f"writing {self.config.out} failed") from bag.error
        now = time.monotonic()
        if now >= self._next_scan:
            self._scan()
        # Woken for the commit too, so an idle stream is still acknowledged within a period.
        self._waiter.wait(min(timeout, bag.next_commit - now))
        taken = self._waiter.take_all(bag.rows)
        bag.tick()
        if taken and self.config.take_period:
            time.sleep(self.config.take_period)

    def run(self, stop: threading.Event) -> None:
        """Record until ``stop`` is set (from a signal handler, another thread, ...)."""
        while not stop.is_set():
            self.spin_once()

    @property
    def topics(self) -> list[str]:
        """Topics subscribed so far."""
        return sorted(self._subscriptions)

    @property
    def status(self) -> BagStatus:
        """Written and acknowledged counters, by topic."""
        return self._bag.status

    @property
    def received(self) -> dict[str, int]:
        """Messages taken from DDS so far, by topic."""
        return dict(zip(self._subscriptions, self._waiter.taken, strict=True)) if self._waiter else {}

    # -- discovery

    def _scan(self) -> None:
        self._next_scan = time.monotonic() + self.config.scan_period
        found = []
        for name, types in self._node.get_topic_names_and_types():
            if name in self._subscriptions or name in self._skipped:
                continue
            if self._wanted and name not in self._wanted:
                continue
            if not self._wanted and not self.config.include_hidden and topic_or_service_is_hidden(name):
                continue
            if len(types) != 1:
                self._skip(name, f"it carries {len(types)} types: {', '.join(types)}")
                continue
            # Wait for a publisher: its QoS decides the subscription's and goes into the bag.
            if self._node.count_publishers(name):
                found.append((name, types[0]))
        self._add_topics(found)

    def _add_topics(self, topics: Iterable[tuple[str, str]]) -> None:
        added = [name for name, msgtype in topics if self._subscribe(name, msgtype)]
        if added:
            self.say(f"recording {len(self._subscriptions)} topics: {' '.join(self.topics)}")

    def _skip(self, name: str, why: str) -> None:
        self._skipped.add(name)
        self._node.get_logger().warning(f"not recording {name}: {why}")

    def _definition(self, msgtype: str) -> tuple[str, str]:
        """Message definition and RIHS01 hash of ``msgtype`` (raises if it cannot be known)."""
        if msgtype not in self._typestore.fielddefs:
            package = msgtype.split("/")[0]
            share = Path(get_package_share_directory(package))
            self._typestore.register(types_from_msg_dir(package, share / "msg"))
        msgdef, _ = self._typestore.generate_msgdef(msgtype, ros_version=2)
        return msgdef, self._typestore.hash_rihs01(msgtype)

    def _subscribe(self, name: str, msgtype: str) -> bool:
        try:
            cls = message_class(msgtype)
            msgdef, rihs01 = self._definition(msgtype)
        except (ImportError, PackageNotFoundError, FileNotFoundError, KeyError, TypesysError) as exc:
            self._skip(name, f"no definition of {msgtype} ({exc})")
            return False
        publishers = self._node.get_publishers_info_by_topic(name)
        offered = [str(p.topic_type_hash) for p in publishers if p.topic_type_hash.version > 0]
        if any(h != rihs01 for h in offered):
            self._node.get_logger().warning(
                f"{name}: the publishers' type hash {offered} differs from the installed definition's {rihs01}"
            )
        key = self._bag.add_topic(name, msgtype, msgdef, rihs01, [offered_qos(p) for p in publishers])
        qos = subscription_qos(publishers, self.config.depth)
        if name in self.config.latched:
            qos.reliability, qos.durability = ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL
        subscription = self._create_subscription(cls, name, qos)
        self._subscriptions[name] = subscription
        self._waiter.add(subscription, key)
        return True

    def _create_subscription(self, cls: type, name: str, qos: QoSProfile) -> Any:
        # The waiter runs these event callbacks; rclpy's default ones (incompatible type) come along.
        events = SubscriptionEventCallbacks(
            message_lost=lambda status: self._on_lost(name, status.total_count_change),
            incompatible_qos=lambda _: self._node.get_logger().warning(f"{name}: a publisher's QoS is incompatible"),
        )
        try:
            return self._node.create_subscription(
                cls, name, _taken_by_the_waiter, qos, raw=True, event_callbacks=events
            )
        except UnsupportedEventTypeError:
            return self._node.create_subscription(cls, name, _taken_by_the_waiter, qos, raw=True)

    def _on_lost(self, topic: str, count: int) -> None:
        self.lost[topic] += count
        self._node.get_logger().warning(f"{topic}: DDS reports {count} lost messages")


def record_command(
    out: str | Path,
    topics: Iterable[str] = (),
    python: str = sys.executable,
    script: str | Path = RECORD_SCRIPT,
    **options: object,
) -> list[str]:
    """Command line that runs the ``record`` command.

    Parameters
    ----------
    out : str or Path
        Bag directory to create.
    topics : iterable of str
        Topic specs (``/name`` or ``/name:pkg/msg/Type``); empty records all.
    python : str
        Interpreter to run it with.
    script : str or Path
        The ``record.py`` to run; another checkout's for a before/after comparison.
    **options
        Further ``RecorderConfig`` fields as ``--option value`` (``commit_period=0.05`` gives
        ``--commit-period 0.05``; True gives a bare flag).
    """
    argv = [python, str(script), "--out", str(out)]
    if topics:
        argv += ["--topics", *topics]
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        if value is True:
            argv.append(flag)
        elif isinstance(value, list | tuple):
            argv += [flag, *map(str, value)]
        else:
            argv += [flag, str(value)]
    return argv


def recorder_process(
    out: str | Path, env: Mapping[str, str], topics: Iterable[str] = (), log_path: Path | None = None, **options: object
) -> NodeProcess:
    """A (not yet started) :class:`NodeProcess` running the recorder; see :func:`record_command`."""
    return NodeProcess("recorder", record_command(out, topics, **options), dict(env), log_path, hold_stop_signals=True)
