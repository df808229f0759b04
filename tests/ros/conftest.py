"""Fixtures for tests that start ROS processes.

The session reserves its own ROS_DOMAIN_ID (held by a bound loopback port, so two
test runs on one machine never share a domain) and keeps discovery on loopback. Every
node process a test starts through ``launcher`` is stopped when the test ends, passed
or failed.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

try:
    import rclpy
    from rclpy.node import Node
except ImportError as exc:  # pragma: no cover - environment error, not a test outcome
    raise RuntimeError("rclpy not importable: run the tests with `make test` (it sources install/)") from exc

from ebrake_bringup.domain import DomainLease, acquire_domain_id, apply_to_current_process
from ebrake_bringup.processes import NodeGroup


@pytest.fixture(scope="session")
def ros_domain() -> Iterator[DomainLease]:
    """This test session's domain lease; rclpy of the test process runs in it."""
    lease = acquire_domain_id()
    apply_to_current_process(lease)
    rclpy.init()
    try:
        yield lease
    finally:
        rclpy.shutdown()
        lease.release()


@pytest.fixture
def ros_env(ros_domain: DomainLease) -> dict[str, str]:
    """Environment for child node processes: the session's domain, loopback discovery."""
    return ros_domain.env()


@pytest.fixture
def test_node(ros_domain: DomainLease, request: pytest.FixtureRequest) -> Iterator[Node]:
    """A node in the test process, for subscriptions and graph waits."""
    node = rclpy.create_node("test_" + request.node.name.split("[")[0][:40])
    try:
        yield node
    finally:
        node.destroy_node()


@pytest.fixture
def launcher(tmp_path) -> Iterator[NodeGroup]:
    """Node processes started in a test; all stopped at teardown, logs under tmp_path."""
    group = NodeGroup(log_dir=tmp_path)
    try:
        yield group
    finally:
        group.stop_all()
