"""The recorder, as a separate process over DDS: every message in the bag, intact; a kill loses nothing acknowledged.

Run as a script, this module is the publisher process of these tests:
``python test_recorder.py COUNT RATE_HZ`` publishes COUNT messages on each of :data:`TOPICS` at
RATE_HZ once every topic has a subscriber, then stays until SIGINT.
"""

from __future__ import annotations

import os
import re
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from msg_samples import sample
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

import ebrake_msgs.msg as ebrake_msgs
from ebrake_tools.bag import acknowledged_counts, make_typestore, read_bag
from ebrake_tools.msg_yaml import message_to_plain
from ebrake_tools.processes import NodeProcess, wait_until
from ebrake_tools.recorder import Recorder, RecorderConfig, TopicSpec, recorder_process

HERE = Path(__file__).resolve()
SCRIPTS = HERE.parents[2] / "scripts"
TOPICS = {
    "/rec/wheel_states": ebrake_msgs.WheelStates,
    "/rec/ground_truth": ebrake_msgs.GroundTruth,
    "/rec/sim_status": ebrake_msgs.SimStatus,
}
DT_NS = 1_000_000
"""Sim time between two messages of a sequence, ns."""


def counted(msg_type: type, k: int):
    """Message k of a topic's sequence: the fully populated sample, stamped and numbered k."""
    msg = sample(msg_type)
    msg.step = k
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * DT_NS, 1_000_000_000)
    return msg


def publish(count: int, rate: float) -> None:
    """The publisher process: ``count`` messages per topic at ``rate`` Hz, then idle until SIGINT."""
    rclpy.init()
    node = rclpy.create_node("counted_publisher")
    # Deep enough for the whole sequence: the reliable writer never drops one a slow reader lacks.
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=count,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
    publishers = {topic: node.create_publisher(t, topic, qos) for topic, t in TOPICS.items()}
    try:
        while any(p.get_subscription_count() == 0 for p in publishers.values()):
            rclpy.spin_once(node, timeout_sec=0.02)
        start = time.monotonic()
        for k in range(count):
            time.sleep(max(0.0, start + k / rate - time.monotonic()))
            for topic, pub in publishers.items():
                pub.publish(counted(TOPICS[topic], k))
        print(f"published {count}", flush=True)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def start_publisher(launcher, env, tmp_path: Path, count: int, rate: float) -> NodeProcess:
    argv = [sys.executable, str(HERE), str(count), str(rate)]
    # This module imports ebrake_tools, which pytest finds through its pythonpath setting.
    env = {**env, "PYTHONPATH": os.pathsep.join([str(SCRIPTS), env.get("PYTHONPATH", "")])}
    return launcher.add(NodeProcess("counted_publisher", argv, env, tmp_path / "publisher.log").start())


def wait_acknowledged(out: Path, expected: dict[str, int], *procs: NodeProcess, timeout: float = 30.0) -> None:
    """Until the bag's metadata.yaml counts at least ``expected``, failing early if a process died."""

    def reached() -> bool:
        for proc in procs:
            assert proc.returncode is None, f"{proc.name} exited {proc.returncode}\n{proc.log_tail()}"
        have = acknowledged_counts(out)
        return all(have.get(topic, 0) >= n for topic, n in expected.items())

    assert wait_until(reached, timeout), f"acknowledged {acknowledged_counts(out)}\n{procs[0].log_tail()}"


def printed_acknowledged(proc: NodeProcess) -> list[int]:
    return [int(m) for m in re.findall(r"^acknowledged (\d+) messages$", proc.log_path.read_text(), re.M)]


def assert_sequences(bag_path: Path, counts: dict[str, int]) -> None:
    """The bag holds, per topic, exactly messages 0..count-1 in order, every field as published."""
    with AnyReader([bag_path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        got: dict[str, list] = {topic: [] for topic in counts}
        for connection, _, raw in reader.messages([c for c in reader.connections if c.topic in counts]):
            got[connection.topic].append(message_to_plain(reader.deserialize(raw, connection.msgtype)))
    for topic, n in counts.items():
        assert len(got[topic]) == n, topic
        for k, msg in enumerate(got[topic]):
            assert msg == message_to_plain(counted(TOPICS[topic], k)), f"{topic} message {k}"


def test_recorder_records_every_message_of_topics_that_appear_later(ros_env, launcher, tmp_path):
    """Record-all mode, started before any publisher: late topics are found, every message lands intact."""
    out, count = tmp_path / "bag", 300
    recorder = launcher.add(recorder_process(out, ros_env, log_path=tmp_path / "recorder.log", status_period=0))
    recorder.start()
    assert wait_until(lambda: (out / "metadata.yaml").exists(), 20.0), recorder.log_tail()
    publisher = start_publisher(launcher, ros_env, tmp_path, count, rate=1000.0)
    wait_acknowledged(out, dict.fromkeys(TOPICS, count), recorder, publisher)
    assert recorder.stop() == 0, recorder.log_tail()

    log = recorder.log_path.read_text()
    assert re.search(r"^recording \d+ topics: .*/rec/wheel_states", log, re.M), log
    assert re.search(r"^stopped: \d+ messages on \d+ topics in ", log, re.M), log
    assert "differs from the installed definition" not in log, log  # the graph's type hashes matched
    assert_sequences(out, dict.fromkeys(TOPICS, count))

    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "sqlite3" and meta["version"] == 9
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert meta["message_count"] == sum(t["message_count"] for t in topics.values())
    typestore = make_typestore({"ebrake_msgs": HERE.parents[2] / "src" / "ebrake_msgs" / "msg"})
    for topic, msg_type in TOPICS.items():
        info = topics[topic]
        msgtype = f"ebrake_msgs/msg/{msg_type.__name__}"
        assert info["message_count"] == count
        assert info["topic_metadata"]["type"] == msgtype
        assert info["topic_metadata"]["serialization_format"] == "cdr"
        assert info["topic_metadata"]["type_description_hash"] == typestore.hash_rihs01(msgtype)
        (offered,) = info["topic_metadata"]["offered_qos_profiles"]
        assert (offered["reliability"], offered["durability"]) == ("reliable", "volatile")

    # What the report reads: the same sequences as arrays.
    bag = read_bag(out, TOPICS)
    assert bag.counts == dict.fromkeys(TOPICS, count)
    gt = bag["/rec/ground_truth"]
    np.testing.assert_array_equal(gt["step"], np.arange(count))
    np.testing.assert_allclose(gt["header.stamp"], np.arange(count) * DT_NS * 1e-9, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(gt["angular_rate"], np.tile(sample(ebrake_msgs.GroundTruth).angular_rate, (count, 1)))
    assert (np.diff(bag.topics["/rec/ground_truth"].receive_time_ns) >= 0).all()


def test_killed_recorder_keeps_every_acknowledged_message(ros_env, launcher, tmp_path):
    """SIGKILL mid-stream: the bag stays readable and holds every message acknowledged before the kill."""
    out, count = tmp_path / "bag", 4000
    recorder = launcher.add(
        recorder_process(out, ros_env, topics=list(TOPICS), log_path=tmp_path / "recorder.log", status_period=0)
    )
    recorder.start()
    publisher = start_publisher(launcher, ros_env, tmp_path, count, rate=1000.0)
    wait_acknowledged(out, dict.fromkeys(TOPICS, 500), recorder, publisher)
    os.killpg(recorder.process.pid, signal.SIGKILL)
    assert recorder.wait(10) == -signal.SIGKILL
    acknowledged, printed = acknowledged_counts(out), printed_acknowledged(recorder)
    publisher.stop()

    bag = read_bag(out)
    for topic in TOPICS:
        steps = bag[topic]["step"]
        assert acknowledged[topic] <= len(steps) < count, topic
        np.testing.assert_array_equal(steps, np.arange(len(steps)), err_msg=f"{topic}: a message is missing")
    assert printed and printed[-1] <= sum(bag.counts.values())
    assert_sequences(out, bag.counts)


def test_typed_topics_are_recorded_from_the_first_message_into_mcap(ros_env, launcher, tmp_path):
    """Typed specs subscribe before any publisher exists; MCAP storage; SIGTERM stops cleanly."""
    out, count = tmp_path / "bag", 100
    specs = [f"{topic}:ebrake_msgs/msg/{t.__name__}" for topic, t in TOPICS.items()]
    recorder = launcher.add(
        recorder_process(
            out, ros_env, topics=specs, log_path=tmp_path / "recorder.log", storage="mcap", status_period=0
        )
    )
    recorder.start()
    assert wait_until(lambda: "recording 3 topics" in recorder.log_path.read_text(), 20.0), recorder.log_tail()
    start_publisher(launcher, ros_env, tmp_path, count, rate=1000.0)
    # MCAP acknowledges nothing before its summary is written at the end; it reports what it wrote.
    written = f"written {3 * count} messages"
    assert wait_until(lambda: written in recorder.log_path.read_text(), 30.0), recorder.log_tail()
    os.killpg(recorder.process.pid, signal.SIGTERM)
    assert recorder.wait(20) == 0, recorder.log_tail()

    assert printed_acknowledged(recorder) == [3 * count]
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap"
    assert_sequences(out, dict.fromkeys(TOPICS, count))
    with AnyReader([out]) as reader:
        for connection in reader.connections:
            # Subscribed before the publisher existed: no offered QoS was known.
            assert connection.ext.offered_qos_profiles == []


def test_recorder_class_records_in_process(test_node, tmp_path):
    """The Python API: a Recorder driven by the caller's loop, status lines to a callback."""
    lines: list[str] = []
    config = RecorderConfig(out=tmp_path / "bag", topics=(TopicSpec("/inproc", "ebrake_msgs/msg/GroundSpeed"),))
    with Recorder(config, say=lines.append) as recorder:
        pub = test_node.create_publisher(ebrake_msgs.GroundSpeed, "/inproc", 100)
        assert wait_until(lambda: pub.get_subscription_count() > 0, 20.0)
        for k in range(20):
            pub.publish(ebrake_msgs.GroundSpeed(step=k, speed=0.5 * k))
        deadline = time.monotonic() + 20.0
        while recorder.status.acknowledged.get("/inproc", 0) < 20 and time.monotonic() < deadline:
            recorder.spin_once()
        assert recorder.topics == ["/inproc"]
    assert lines[0] == "recording 1 topics: /inproc" and lines[-1].startswith("stopped: 20 messages on 1 topics")
    bag = read_bag(tmp_path / "bag")
    np.testing.assert_array_equal(bag["/inproc"]["speed"], 0.5 * np.arange(20))


def test_recorder_refuses_to_overwrite_a_bag(ros_env, launcher, tmp_path):
    (tmp_path / "bag").mkdir()
    recorder = launcher.add(recorder_process(tmp_path / "bag", ros_env, log_path=tmp_path / "recorder.log")).start()
    assert recorder.wait(30) == 1
    assert "exists" in recorder.log_tail()


@pytest.mark.parametrize(
    ("field", "value"),
    [("depth", 0), ("commit_period", 0.0), ("scan_period", -1.0), ("status_period", -1.0), ("storage", "bag1")],
)
def test_config_rejects_out_of_range_values(field, value):
    with pytest.raises(ValueError, match=f"RecorderConfig.{field} must"):
        RecorderConfig(out=Path("bag"), **{field: value})


def test_topic_spec_parses_and_validates():
    assert TopicSpec.parse("/a/b:ebrake_msgs/msg/GroundSpeed") == TopicSpec("/a/b", "ebrake_msgs/msg/GroundSpeed")
    assert TopicSpec.parse("/a") == TopicSpec("/a")
    with pytest.raises(ValueError, match="TopicSpec.name"):
        TopicSpec.parse("relative")
    with pytest.raises(ValueError, match="TopicSpec.msgtype"):
        TopicSpec.parse("/a:GroundSpeed")


def test_record_cli_rejects_a_bad_option_with_usage_error(ros_env, launcher, tmp_path):
    argv = [sys.executable, str(SCRIPTS / "record.py"), "--out", str(tmp_path / "b")]
    proc = launcher.add(NodeProcess("recorder", [*argv, "--depth", "0"], ros_env, tmp_path / "r.log").start())
    assert proc.wait(30) == 2
    assert "RecorderConfig.depth must be" in proc.log_tail()


if __name__ == "__main__":
    publish(int(sys.argv[1]), float(sys.argv[2]))
