"""The recorder, as a separate process over DDS: every message in the bag, intact; a kill loses nothing acknowledged.

Run as a script, this module is the publisher process of these tests:
``python test_recorder.py COUNT RATE_HZ`` publishes COUNT messages on each of :data:`TOPICS` at
RATE_HZ once every topic has a subscriber, then stays until SIGINT.
"""

from __future__ import annotations

import os
import re
import signal
import sqlite3
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from msg_samples import sample
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader, StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore

import ebrake_msgs.msg as ebrake_msgs
from ebrake_bringup.bag import CheckpointWriter, acknowledged_counts, make_typestore, read_bag
from ebrake_bringup.bag_batch import BatchWriter
from ebrake_bringup.msg_yaml import message_to_plain
from ebrake_bringup.processes import NodeProcess, wait_until
from ebrake_bringup.raw_waiter import RawSubscriptionWaiter
from ebrake_bringup.recorder import Recorder, recorder_process
from ebrake_bringup.recorder_config import RecorderConfig, TopicSpec

HERE = Path(__file__).resolve()
SCRIPTS = HERE.parents[2] / "scripts"
TOPICS = {
    "/rec/wheel_states": ebrake_msgs.WheelStates,
    "/rec/ground_truth": ebrake_msgs.GroundTruth,
    "/rec/sim_status": ebrake_msgs.SimStatus,
}
DT_NS = 1_000_000
"""Sim time between two messages of a sequence, ns."""
T0_NS = 1_700_000_000_000_000_000
"""A reception time, ns since the Unix epoch."""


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
    # This module imports ebrake_bringup, which pytest finds through its pythonpath setting.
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


def _subscription_durability(node, topic: str) -> list[DurabilityPolicy]:
    return [info.qos_profile.durability for info in node.get_subscriptions_info_by_topic(topic)]


def test_latched_topic_gets_what_was_sent_before_the_match(test_node, tmp_path):
    """A latched topic is subscribed transient-local before any publisher exists, so messages a latched
    publisher sends before its writer has matched the recorder's reader still reach the bag."""
    latched, plain = "/latched_est", "/plain_est"
    spec = "ebrake_msgs/msg/GroundSpeed"
    config = RecorderConfig(
        out=tmp_path / "bag", topics=(TopicSpec(latched, spec), TopicSpec(plain, spec)), latched=(latched,)
    )
    with Recorder(config) as recorder:
        assert wait_until(lambda: len(_subscription_durability(test_node, latched)) == 1, 20.0)
        assert _subscription_durability(test_node, latched) == [DurabilityPolicy.TRANSIENT_LOCAL]
        assert wait_until(lambda: len(_subscription_durability(test_node, plain)) == 1, 20.0)
        assert _subscription_durability(test_node, plain) == [DurabilityPolicy.VOLATILE]
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        pub = test_node.create_publisher(ebrake_msgs.GroundSpeed, latched, qos)
        for k in range(20):  # at once, before the match: only the publisher's history can deliver them
            pub.publish(ebrake_msgs.GroundSpeed(step=k, speed=0.5 * k))
        deadline = time.monotonic() + 20.0
        while recorder.status.acknowledged.get(latched, 0) < 20 and time.monotonic() < deadline:
            recorder.spin_once()
    np.testing.assert_array_equal(read_bag(tmp_path / "bag")[latched]["step"], np.arange(20))


def test_latched_must_name_a_typed_topic():
    with pytest.raises(ValueError, match="RecorderConfig.latched must"):
        RecorderConfig(out=Path("bag"), topics=(TopicSpec("/a", None),), latched=("/a",))


def test_recorder_refuses_to_overwrite_a_bag(ros_env, launcher, tmp_path):
    """An existing --out is a wrong argument: one line, status 2, before ROS starts."""
    (tmp_path / "bag").mkdir()
    recorder = launcher.add(recorder_process(tmp_path / "bag", ros_env, log_path=tmp_path / "recorder.log")).start()
    assert recorder.wait(30) == 2
    assert "exists" in recorder.log_tail()
    assert "Traceback" not in recorder.log_tail()


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("depth", 0),
        ("commit_period", 0.0),
        ("scan_period", -1.0),
        ("take_period", -0.001),
        ("take_period", 0.1),  # not below the default commit period
        ("status_period", -1.0),
        ("storage", "bag1"),
    ],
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


# -- the pieces of the hot path: batch writes and the raw wait set

PLUGINS = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}


JAZZY = get_typestore(Stores.ROS2_JAZZY)


def _string_rows(connection_ids: list[int], count: int) -> list[tuple[int, int, bytes]]:
    """``count`` rows per connection, interleaved, with timestamps out of order and distinct payloads."""
    String = JAZZY.types["std_msgs/msg/String"]
    return [
        (cid, T0_NS + 7919 * ((31 * k) % count), JAZZY.serialize_cdr(String(data=f"{cid}:{k}"), String.__msgtype__))
        for k in range(count)
        for cid in connection_ids
    ]


def _write_bag(writer: Writer, batched: bool) -> None:
    ids = [writer.add_connection(topic, "std_msgs/msg/String", typestore=JAZZY).id for topic in ("/a", "/b", "/c")]
    rows = _string_rows(ids, 97)
    if not batched:
        connections = {c.id: c for c in writer.connections}
        for cid, timestamp, data in rows:
            writer.write(connections[cid], timestamp, data)
        return
    for start, end in ((0, 1), (1, 150), (150, 150), (150, len(rows))):  # uneven, one of them empty
        writer.write_rows(rows[start:end])
        if writer.can_checkpoint:
            writer.checkpoint()


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_batch_writes_make_the_bag_that_message_by_message_writes_make(tmp_path, storage):
    """write_rows in uneven batches (checkpointed between them with sqlite3) equals rosbags' write per message."""
    with Writer(tmp_path / "plain", version=9, storage_plugin=PLUGINS[storage]) as writer:
        _write_bag(writer, batched=False)
    with BatchWriter(tmp_path / "batched", storage) as writer:
        _write_bag(writer, batched=True)

    metas = []
    for name in ("plain", "batched"):
        info = yaml.safe_load((tmp_path / name / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        info["relative_file_paths"] = info["files"][0]["path"] = "<file>"
        metas.append(info)
    assert metas[0] == metas[1]
    assert metas[1]["message_count"] == 3 * 97
    with Reader(tmp_path / "plain") as a, Reader(tmp_path / "batched") as b:
        assert [(c.topic, t, d) for c, t, d in a.messages()] == [(c.topic, t, d) for c, t, d in b.messages()]


def _checkpointed(bag: Path) -> tuple[str, list[tuple[int, str]]]:
    """The bag's metadata.yaml and the database's metadata rows, as committed."""
    with sqlite3.connect(f"file:{bag / bag.name}.db3?mode=ro", uri=True) as conn:
        rows = conn.execute("SELECT metadata_version, metadata FROM metadata").fetchall()
    return (bag / "metadata.yaml").read_text(), rows


def test_batch_checkpoint_writes_exactly_what_rosbags_renders(tmp_path):
    """The filled-in metadata template equals CheckpointWriter.checkpoint (rosbags' Writer.close), byte for byte."""
    typestore = make_typestore({"ebrake_msgs": HERE.parents[2] / "src" / "ebrake_msgs" / "msg"})
    qos = [
        Qos(
            QosHistory.KEEP_LAST,
            7,
            QosReliability.RELIABLE,
            QosDurability.VOLATILE,
            QosTime(9, 8),
            QosTime(0, 0),
            QosLiveliness.AUTOMATIC,
            QosTime(1, 2),
            False,
        )
    ]
    bag = tmp_path / "bag"
    with BatchWriter(bag) as writer:
        states = []

        def compare() -> None:
            writer.checkpoint()
            fast = _checkpointed(bag)
            CheckpointWriter.checkpoint(writer)
            assert fast == _checkpointed(bag)
            states.append(fast[0])

        compare()  # no connection yet
        ids = [writer.add_connection("/a", "ebrake_msgs/msg/WheelStates", typestore=typestore).id]
        compare()  # one connection, no message: rosbags' "empty" start time and duration
        writer.write_rows(_string_rows(ids, 5))
        compare()
        for topic in ("/b", "/c"):
            connection = writer.add_connection(topic, "std_msgs/msg/String", typestore=JAZZY, offered_qos_profiles=qos)
            ids.append(connection.id)
        compare()
        writer.write_rows(_string_rows(ids, 1234))
        compare()
        writer.write_rows(_string_rows(ids[1:2], 3))
        compare()
    assert len(set(states)) == len(states), "a checkpoint did not change metadata.yaml"
    assert acknowledged_counts(bag) == {"/a": 5 + 1234, "/b": 1234 + 3, "/c": 1234}


def test_batch_write_to_an_unknown_connection_writes_nothing(tmp_path):
    with BatchWriter(tmp_path / "bag") as writer:
        cid = writer.add_connection("/a", "std_msgs/msg/String", typestore=JAZZY).id
        rows = _string_rows([cid], 3)
        with pytest.raises(WriterError, match=f"unknown connection ids \\[{cid + 1}\\]"):
            writer.write_rows([*rows, (cid + 1, T0_NS, b"")])
        assert writer.message_counts == {"/a": 0}
    assert read_bag(tmp_path / "bag").counts == {"/a": 0}


def test_waiter_takes_every_message_raw_and_runs_qos_events_without_an_executor(test_node):
    """Rows carry the key, DDS's reception time and the CDR of each message, in order; QoS events reach callbacks."""
    incompatible: list[str] = []
    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    events = SubscriptionEventCallbacks(incompatible_qos=lambda _: incompatible.append("/waiter/b"))
    subs = {
        topic: test_node.create_subscription(
            ebrake_msgs.GroundSpeed, topic, lambda _: None, reliable, raw=True, event_callbacks=events
        )
        for topic in ("/waiter/a", "/waiter/b")
    }
    waiter = RawSubscriptionWaiter(test_node.context)
    for key, sub in enumerate(subs.values(), start=10):
        waiter.add(sub, key)
    good = test_node.create_publisher(ebrake_msgs.GroundSpeed, "/waiter/a", reliable)
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    test_node.create_publisher(ebrake_msgs.GroundSpeed, "/waiter/b", best_effort)  # a reliable reader refuses it
    assert wait_until(lambda: good.get_subscription_count() == 1, 20.0)
    messages = [ebrake_msgs.GroundSpeed(step=k, speed=0.5 * k) for k in range(50)]
    before = time.time_ns()
    for msg in messages:
        good.publish(msg)

    rows: list[tuple[int, int, bytes]] = []
    deadline = time.monotonic() + 20.0
    while (len(rows) < len(messages) or not incompatible) and time.monotonic() < deadline:
        waiter.wait(0.1)
        waiter.take_all(rows)
    # Compared deserialized: CDR alignment padding is not initialized by the middleware.
    assert [(key, deserialize_message(data, ebrake_msgs.GroundSpeed)) for key, _, data in rows] == [
        (10, m) for m in messages
    ]
    assert all(before <= t <= time.time_ns() for _, t, _ in rows)
    assert waiter.taken == [len(messages), 0]
    assert incompatible, "the incompatible-QoS event of /waiter/b never reached its callback"


def test_waiter_refuses_a_deserializing_subscription(test_node):
    sub = test_node.create_subscription(ebrake_msgs.GroundSpeed, "/waiter/typed", lambda _: None, 10)
    with pytest.raises(ValueError, match="must be a raw subscription"):
        RawSubscriptionWaiter(test_node.context).add(sub, 0)


if __name__ == "__main__":
    publish(int(sys.argv[1]), float(sys.argv[2]))
