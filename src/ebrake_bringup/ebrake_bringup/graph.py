"""Wait on the ROS graph (publisher and subscriber counts) instead of sleeping."""

from __future__ import annotations

import time
from collections.abc import Callable

import rclpy
from rclpy.executors import Executor
from rclpy.node import Node


def _wait(
    node: Node,
    count,
    topic: str,
    n: int,
    timeout: float,
    what: str,
    executor: Executor | None,
    check: Callable[[], None] | None,
) -> None:
    deadline = time.monotonic() + timeout
    while count(topic) < n:
        if check is not None:
            check()
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what} on {topic}: {count(topic)} of {n} after {timeout:.1f} s")
        rclpy.spin_once(node, executor=executor, timeout_sec=0.05)


def wait_for_publishers(
    node: Node,
    topic: str,
    n: int = 1,
    timeout: float = 15.0,
    executor: Executor | None = None,
    check: Callable[[], None] | None = None,
) -> None:
    """Block until ``topic`` has at least ``n`` publishers, as seen by ``node`` (spun by ``executor``).

    ``check`` is called on every turn (about every 50 ms); what it raises ends the wait (a node that died).
    """
    _wait(node, node.count_publishers, topic, n, timeout, "publishers", executor, check)


def wait_for_subscribers(
    node: Node,
    topic: str,
    n: int = 1,
    timeout: float = 15.0,
    executor: Executor | None = None,
    check: Callable[[], None] | None = None,
) -> None:
    """Block until ``topic`` has at least ``n`` subscribers, as seen by ``node`` (spun by ``executor``).

    ``check`` is called on every turn (about every 50 ms); what it raises ends the wait (a node that died).
    """
    _wait(node, node.count_subscribers, topic, n, timeout, "subscribers", executor, check)
