"""Every ebrake message crosses DDS between two processes intact."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest
import rclpy
from msg_samples import MESSAGE_TYPES, sample, topic_of
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ebrake_bringup.processes import NodeProcess

HERE = Path(__file__).parent


def test_every_message_type_round_trips(ros_env, test_node, launcher, tmp_path):
    publisher = launcher.add(
        NodeProcess(
            "sample_publisher", [sys.executable, str(HERE / "publish_samples.py")], ros_env, tmp_path / "publisher.log"
        ).start()
    )
    received: dict[type, object] = {}
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    for msg_type in MESSAGE_TYPES:
        test_node.create_subscription(
            msg_type, topic_of(msg_type), lambda m, t=msg_type: received.setdefault(t, m), qos
        )
    deadline = time.monotonic() + 30.0
    while len(received) < len(MESSAGE_TYPES) and time.monotonic() < deadline:
        assert publisher.returncode is None, publisher.log_tail()
        rclpy.spin_once(test_node, timeout_sec=0.1)
    missing = [t.__name__ for t in MESSAGE_TYPES if t not in received]
    assert not missing, f"not received: {missing}\n{publisher.log_tail()}"
    for msg_type in MESSAGE_TYPES:
        assert received[msg_type] == sample(msg_type), msg_type.__name__


@pytest.mark.parametrize("msg_type", MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_sample_fills_every_field(msg_type):
    """The round-trip test is only as strong as its sample: no field may keep its default."""
    default, filled = msg_type(), sample(msg_type)
    for name in msg_type.get_fields_and_field_types():
        probe = sample(msg_type)
        setattr(probe, name, getattr(default, name))
        assert probe != filled, f"{msg_type.__name__}.{name} keeps its default value in the sample"
