"""Bags on disk without ROS: reading back into arrays, checkpoints, and what a killed writer leaves."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from ebrake_bringup.bag import CheckpointWriter, acknowledged_counts, make_typestore, read_bag, recover

ROOT = Path(__file__).resolve().parents[1]
MSG_DIR = ROOT / "src" / "ebrake_msgs" / "msg"
TYPESTORE = make_typestore({"ebrake_msgs": MSG_DIR})
T0_NS = 1_700_000_000_000_000_000
"""Receive time of the first message, ns since the epoch; message k arrives k ms later."""


def _stamp(k: int):
    Time = TYPESTORE.types["builtin_interfaces/msg/Time"]
    return Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000)


def wheel_states(k: int):
    """Message k of a WheelStates sequence: every field derived from k."""
    WheelStates = TYPESTORE.types["ebrake_msgs/msg/WheelStates"]
    Header = TYPESTORE.types["std_msgs/msg/Header"]
    return WheelStates(
        header=Header(stamp=_stamp(k), frame_id=f"f{k}"),
        step=k,
        angular_rate=np.array([k + 0.5, -k - 0.25]),
        brake_torque=np.array([10.0 * k, 20.0 * k]),
    )


def sim_status(k: int):
    """Message k of a SimStatus sequence."""
    SimStatus = TYPESTORE.types["ebrake_msgs/msg/SimStatus"]
    Header = TYPESTORE.types["std_msgs/msg/Header"]
    return SimStatus(
        header=Header(stamp=_stamp(k), frame_id=""),
        step=k,
        state=k % 3,
        position=0.5 * k,
        elapsed=0.001 * k,
        stopping_distance=100.0 + k,
        stopping_time=5.0 + 0.5 * k,
        missed_steps=2 * k,
        rejected_commands=3 * k,
        deadline_misses=4 * k,
        reason="x" * (k % 4),
        topics=["/a"] * (k % 2),
        published=np.full(k % 2, k, dtype=np.uint64),
        every=np.full(k % 2, 1, dtype=np.uint64),
    )


SEQUENCES = {"/wheel_states": wheel_states, "/sim_status": sim_status}
COUNTS = {"/wheel_states": 50, "/sim_status": 20}
ALL = {topic: range(n) for topic, n in COUNTS.items()}


def _write_messages(writer: Writer, ranges: dict[str, range]) -> None:
    connections = {c.topic: c for c in writer.connections}
    for topic, steps in ranges.items():
        for k in steps:
            msg = SEQUENCES[topic](k)
            writer.write(connections[topic], T0_NS + k * 1_000_000, TYPESTORE.serialize_cdr(msg, msg.__msgtype__))


def _add_topics(writer: Writer) -> None:
    for topic, make in SEQUENCES.items():
        writer.add_connection(topic, make(0).__msgtype__, typestore=TYPESTORE)


@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP], ids=["sqlite3", "mcap"])
def test_read_bag_round_trips_a_rosbags_bag(tmp_path, storage):
    with Writer(tmp_path / "bag", version=9, storage_plugin=storage) as writer:
        _add_topics(writer)
        writer.add_connection("/empty", "ebrake_msgs/msg/GroundTruth", typestore=TYPESTORE)
        _write_messages(writer, ALL)
    bag = read_bag(tmp_path / "bag")

    assert bag.counts == {**COUNTS, "/empty": 0}
    assert bag.types == {
        "/wheel_states": "ebrake_msgs/msg/WheelStates",
        "/sim_status": "ebrake_msgs/msg/SimStatus",
        "/empty": "ebrake_msgs/msg/GroundTruth",
    }
    k = np.arange(COUNTS["/wheel_states"])
    ws = bag["/wheel_states"]
    assert list(ws) == ["header.stamp", "header.frame_id", "step", "angular_rate", "brake_torque"]
    np.testing.assert_allclose(ws["header.stamp"], k * 1e-3, rtol=0, atol=1e-12)
    assert ws["header.frame_id"].tolist() == [f"f{i}" for i in k]
    assert ws["step"].dtype == np.uint64 and ws["step"].tolist() == k.tolist()
    np.testing.assert_array_equal(ws["angular_rate"], np.stack([k + 0.5, -k - 0.25], axis=1))
    np.testing.assert_array_equal(ws["brake_torque"], np.stack([10.0 * k, 20.0 * k], axis=1))
    np.testing.assert_array_equal(bag.topics["/wheel_states"].receive_time_ns, T0_NS + k * 1_000_000)

    k = np.arange(COUNTS["/sim_status"])
    ss = bag["/sim_status"]
    assert ss["state"].dtype == np.uint8 and ss["state"].tolist() == (k % 3).tolist()
    np.testing.assert_array_equal(ss["deadline_misses"], 4 * k)
    assert ss["reason"].tolist() == ["x" * (i % 4) for i in k]

    # A topic without messages still has every column, with the right shape.
    empty = bag["/empty"]
    assert empty["angular_rate"].shape == (0, 2) and empty["surface"].shape == (0, 2)
    assert empty["header.stamp"].shape == (0,)


def test_read_bag_selects_topics(tmp_path):
    with Writer(tmp_path / "bag", version=9) as writer:
        _add_topics(writer)
        _write_messages(writer, ALL)
    bag = read_bag(tmp_path / "bag", topics=["/sim_status", "/absent"])
    assert bag.counts == {"/sim_status": COUNTS["/sim_status"]}


def test_checkpointed_bag_equals_a_plain_rosbags_bag(tmp_path):
    """Checkpoints change nothing in the result: same metadata.yaml, same messages, one metadata row."""
    with Writer(tmp_path / "plain", version=9) as writer:
        _add_topics(writer)
        _write_messages(writer, ALL)
    with CheckpointWriter(tmp_path / "checkpointed") as writer:
        writer.checkpoint()
        _add_topics(writer)
        writer.checkpoint()
        _write_messages(writer, {t: range(n // 2) for t, n in COUNTS.items()})
        writer.checkpoint()
        assert acknowledged_counts(tmp_path / "checkpointed") == {t: n // 2 for t, n in COUNTS.items()}
        _write_messages(writer, {t: range(n // 2, n) for t, n in COUNTS.items()})

    plain = yaml.safe_load((tmp_path / "plain" / "metadata.yaml").read_text())
    checkpointed = yaml.safe_load((tmp_path / "checkpointed" / "metadata.yaml").read_text())
    for meta in (plain, checkpointed):
        info = meta["rosbag2_bagfile_information"]
        info["relative_file_paths"] = info["files"][0]["path"] = "<db>"
    assert checkpointed == plain
    with Reader(tmp_path / "plain") as a, Reader(tmp_path / "checkpointed") as b:
        assert [(c.topic, t, d) for c, t, d in a.messages()] == [(c.topic, t, d) for c, t, d in b.messages()]
    with Reader(tmp_path / "checkpointed" / "checkpointed.db3") as reader:
        rows = list(reader.storage.dbconn.execute("SELECT metadata_version FROM metadata"))
    assert rows == [(9,)]


_KILLED_WRITER = textwrap.dedent(
    """
    import os, signal, sys
    sys.path.insert(0, {tests!r})
    from test_bag import ALL, _add_topics, _write_messages
    from ebrake_bringup.bag import CheckpointWriter

    writer = CheckpointWriter({out!r})
    writer.open()
    _add_topics(writer)
    _write_messages(writer, ALL)
    writer.checkpoint()
    if {spill!r}:
        # Force SQLite to write uncommitted pages into the database file, as a commit in
        # progress does: the state a kill in the middle of a commit leaves behind.
        writer.storage.conn.execute("PRAGMA cache_spill=ON")
        writer.storage.conn.execute("PRAGMA cache_size=1")
    _write_messages(writer, {{t: range(1000, 1400) for t in ALL}})
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


@pytest.mark.parametrize("spill", [False, True], ids=["between-commits", "during-commit"])
def test_killed_writer_leaves_the_last_checkpoint(tmp_path, spill):
    out = tmp_path / "bag"
    code = _KILLED_WRITER.format(tests=str(Path(__file__).parent), out=str(out), spill=spill)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "scripts"), os.environ.get("PYTHONPATH", "")])}
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == -9, result.stderr

    journal = out / "bag.db3-journal"
    if spill:
        assert journal.exists(), "the simulated commit in progress left no journal"
    assert acknowledged_counts(out) == COUNTS
    bag = read_bag(out)
    if spill:
        assert not journal.exists(), "the half-written commit was not rolled back"
    assert bag.counts == COUNTS
    assert bag["/wheel_states"]["step"].tolist() == list(range(COUNTS["/wheel_states"]))
    assert recover(out) == []


def test_recover_without_journal_changes_nothing(tmp_path):
    with CheckpointWriter(tmp_path / "bag") as writer:
        _add_topics(writer)
    before = (tmp_path / "bag" / "bag.db3").read_bytes()
    assert recover(tmp_path / "bag") == []
    assert (tmp_path / "bag" / "bag.db3").read_bytes() == before


def test_checkpoint_needs_sqlite3(tmp_path):
    with CheckpointWriter(tmp_path / "bag", storage="mcap") as writer:
        assert not writer.can_checkpoint
        with pytest.raises(RuntimeError, match="sqlite3"):
            writer.checkpoint()


def test_writer_rejects_unknown_storage(tmp_path):
    with pytest.raises(ValueError, match="CheckpointWriter.storage"):
        CheckpointWriter(tmp_path / "bag", storage="bag1")
