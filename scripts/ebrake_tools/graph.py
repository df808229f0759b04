"""Wait on the ROS graph (publisher and subscriber counts) instead of sleeping."""

from __future__ import annotations

import time

import rclpy
from rclpy.node import Node


def _wait(node: Node, count, topic: str, n: int, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while count(topic) < n:
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what} on {topic}: {count(topic)} of {n} after {timeout:.1f} s")
        rclpy.spin_once(node, timeout_sec=0.05)


def wait_for_publishers(node: Node, topic: str, n: int = 1, timeout: float = 15.0) -> None:
    """Block until ``topic`` has at least ``n`` publishers, as seen by ``node``."""
    _wait(node, node.count_publishers, topic, n, timeout, "publishers")


def wait_for_subscribers(node: Node, topic: str, n: int = 1, timeout: float = 15.0) -> None:
    """Block until ``topic`` has at least ``n`` subscribers, as seen by ``node``."""
    _wait(node, node.count_subscribers, topic, n, timeout, "subscribers")


def wait_for_node(node: Node, name: str, timeout: float = 15.0) -> None:
    """Block until a node called ``name`` is on the graph."""
    deadline = time.monotonic() + timeout
    while name not in node.get_node_names():
        if time.monotonic() > deadline:
            raise TimeoutError(f"node {name!r} not on the graph after {timeout:.1f} s")
        rclpy.spin_once(node, timeout_sec=0.05)
