"""echo.py prints messages as ``ros2 topic echo`` does, live over DDS and from a bag."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from msg_samples import MESSAGE_TYPES, sample, topic_of
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Writer

import ebrake_msgs.msg as ebrake_msgs
from ebrake_bringup.bag import make_typestore
from ebrake_bringup.commands import echo
from ebrake_bringup.msg_yaml import echo_text, get_field, message_to_yaml
from ebrake_bringup.processes import NodeProcess

HERE = Path(__file__).resolve()
ROOT = HERE.parents[2]
ECHO = ROOT / "scripts" / "echo.py"


def brake_command() -> ebrake_msgs.BrakeCommand:
    msg = ebrake_msgs.BrakeCommand(step=200, pilot_demand=3000.0, status="fallback: estimate stale")
    msg.header.stamp.sec = 1
    msg.torque = np.array([1500.0, 0.0])
    msg.slip_setpoint = np.array([0.17, 0.131])
    msg.mode = [0, 2]
    return msg


# What `ros2 topic echo /brake_command` prints for brake_command(): PyYAML block style through
# rosidl_runtime_py.message_to_yaml, lists not indented under their key, quoted where YAML needs it.
BRAKE_COMMAND_ECHO = """\
header:
  stamp:
    sec: 1
    nanosec: 0
  frame_id: ''
step: 200
session: 0
torque:
- 1500.0
- 0.0
pilot_demand: 3000.0
slip_setpoint:
- 0.17
- 0.131
mode:
- 0
- 2
status: 'fallback: estimate stale'
---
"""


def from_plain(msg, values: dict):
    """Set an rclpy message from parsed YAML, so rclpy's own equality judges the round trip."""
    assert list(values) == list(msg.get_fields_and_field_types()), type(msg).__name__
    for name, value in values.items():
        if isinstance(value, dict):
            from_plain(getattr(msg, name), value)
        else:
            setattr(msg, name, value)
    return msg


def test_echo_text_matches_ros2_topic_echo():
    assert echo_text(brake_command()) == BRAKE_COMMAND_ECHO


def test_a_selected_field_prints_as_ros2_topic_echo_does():
    msg = brake_command()
    assert echo_text(get_field(msg, "header.stamp")) == "sec: 1\nnanosec: 0\n---\n"
    assert echo_text(get_field(msg, "step")) == "200\n---\n"
    assert echo_text(get_field(msg, "torque")) == f"{msg.torque}\n---\n"  # str(), as ros2 prints a non-message
    with pytest.raises(ValueError, match="no field 'stamp'"):
        get_field(msg, "stamp")


@pytest.mark.parametrize("msg_type", MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_yaml_parses_back_to_the_same_message(msg_type):
    text = message_to_yaml(sample(msg_type))
    assert from_plain(msg_type(), yaml.safe_load(text)) == sample(msg_type)


def test_long_strings_and_arrays_are_truncated_like_ros2_topic_echo():
    msg = brake_command()
    msg.status = "x" * 200
    assert yaml.safe_load(echo_text(msg).removesuffix("---\n"))["status"] == "x" * 128 + "..."
    assert yaml.safe_load(echo_text(msg, truncate_length=None).removesuffix("---\n"))["status"] == "x" * 200
    assert yaml.safe_load(echo_text(msg, truncate_length=1).removesuffix("---\n"))["torque"] == [1500.0, "..."]


def test_special_floats_use_yaml_spellings():
    msg = ebrake_msgs.GroundSpeed(speed=float("nan"))
    assert "speed: .nan\n" in message_to_yaml(msg)
    msg.speed = float("-inf")
    assert "speed: -.inf\n" in message_to_yaml(msg)


def _blocks(text: str) -> list[str]:
    assert text.endswith("---\n"), text
    return text.split("---\n")[:-1]


def test_echo_cli_prints_live_messages(ros_env, launcher, tmp_path):
    launcher.add(
        NodeProcess(
            "sample_publisher", [sys.executable, str(HERE.parent / "publish_samples.py")], ros_env, tmp_path / "pub.log"
        ).start()
    )
    topic = topic_of(ebrake_msgs.GroundTruth)
    echo2 = launcher.add(
        NodeProcess(
            "echo", [sys.executable, str(ECHO), topic, "--count", "2", "--timeout", "30"], ros_env, tmp_path / "e.log"
        )
    )
    assert echo2.start().wait(40) == 0, echo2.log_tail()
    blocks = _blocks(echo2.log_path.read_text())
    assert len(blocks) == 2
    for block in blocks:
        assert block == message_to_yaml(sample(ebrake_msgs.GroundTruth))

    field = launcher.add(
        NodeProcess(
            "echo_field",
            [sys.executable, str(ECHO), topic, "--once", "--field", "header.stamp", "--timeout", "30"],
            ros_env,
            tmp_path / "f.log",
        )
    )
    assert field.start().wait(40) == 0, field.log_tail()
    assert field.log_path.read_text() == echo_text(sample(ebrake_msgs.GroundTruth).header.stamp)


def test_echo_cli_gives_up_on_an_unpublished_topic(ros_env, launcher, tmp_path):
    proc = launcher.add(
        NodeProcess("echo", [sys.executable, str(ECHO), "/nobody", "--timeout", "1"], ros_env, tmp_path / "e.log")
    )
    assert proc.start().wait(30) == 1
    assert "/nobody is not published" in proc.log_tail()


@pytest.fixture
def sample_bag(tmp_path) -> Path:
    """A bag written by rosbags directly, holding rclpy's serialization of two samples per type."""
    typestore = make_typestore({"ebrake_msgs": ROOT / "src" / "ebrake_msgs" / "msg"})
    path = tmp_path / "bag"
    with Writer(path, version=9) as writer:
        for i, msg_type in enumerate(MESSAGE_TYPES):
            connection = writer.add_connection(
                topic_of(msg_type), f"ebrake_msgs/msg/{msg_type.__name__}", typestore=typestore
            )
            for k in range(2):
                msg = sample(msg_type)
                msg.step = k
                writer.write(connection, 1000 * i + k, serialize_message(msg))
    return path


@pytest.mark.parametrize("msg_type", MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_echo_from_a_bag_prints_what_a_live_echo_prints(sample_bag, capsys, msg_type):
    assert echo.main(["echo.py", topic_of(msg_type), "--bag", str(sample_bag)]) == 0
    expected = []
    for k in range(2):
        msg = sample(msg_type)
        msg.step = k
        expected.append(message_to_yaml(msg))
    assert _blocks(capsys.readouterr().out) == expected


def test_echo_cli_reads_a_bag(sample_bag, launcher, tmp_path, ros_env):
    topic = topic_of(ebrake_msgs.BrakeCommand)
    proc = launcher.add(
        NodeProcess(
            "echo",
            [sys.executable, str(ECHO), topic, "--bag", str(sample_bag), "--once", "--field", "step"],
            ros_env,
            tmp_path / "e.log",
        )
    )
    assert proc.start().wait(30) == 0, proc.log_tail()
    assert proc.log_path.read_text() == "0\n---\n"

    missing = launcher.add(
        NodeProcess(
            "echo", [sys.executable, str(ECHO), "/absent", "--bag", str(sample_bag)], ros_env, tmp_path / "m.log"
        )
    )
    assert missing.start().wait(30) == 1
    assert "/absent is not in" in missing.log_tail()
