"""rosbag2 files on disk: type definitions, a crash-robust writer, and reading a bag into numpy arrays.

Pure Python (``rosbags`` and numpy, no rclpy), so that a report can be built from a recorded
bag on any machine. The ROS side of recording lives in :mod:`ebrake_bringup.recorder`.

Crash robustness (sqlite3 storage): :class:`CheckpointWriter` commits one sqlite transaction per
batch and only then rewrites ``metadata.yaml`` (atomically, by rename), so at any instant the
bag directory holds a consistent bag whose ``metadata.yaml`` counts at most what the database
holds. SQLite's rollback journal keeps the database file itself unchanged until a commit; a
process killed *during* a commit leaves a hot journal, which :func:`recover` rolls back.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Nodetype, Typestore

STORAGES = ("sqlite3", "mcap")
"""Storage identifiers as rosbag2 names them (``storage_identifier`` in metadata.yaml)."""

TIME_TYPES = ("builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration")
"""Types flattened to one float64 column in seconds (sec + 1e-9 nanosec)."""

_DTYPES = {
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
    "string": np.str_,
    "wstring": np.str_,
}


# --------------------------------------------------------------------------------------------
# Type definitions


def types_from_msg_dir(package: str, msg_dir: str | Path) -> dict[str, Any]:
    """Parse every ``*.msg`` file of one package into rosbags type definitions.

    Parameters
    ----------
    package : str
        Package name, e.g. ``"ebrake_msgs"``; types are named ``<package>/msg/<file stem>``.
    msg_dir : str or Path
        Folder holding the ``.msg`` files (``share/<package>/msg`` of an install).

    Returns
    -------
    dict
        Type name to rosbags field definitions, ready for ``Typestore.register``.

    Raises
    ------
    FileNotFoundError
        If ``msg_dir`` holds no ``.msg`` file.
    """
    files = sorted(Path(msg_dir).glob("*.msg"))
    if not files:
        raise FileNotFoundError(f"no .msg files in {msg_dir}")
    types: dict[str, Any] = {}
    for path in files:
        types.update(get_types_from_msg(path.read_text(), f"{package}/msg/{path.stem}"))
    return types


def make_typestore(msg_dirs: Mapping[str, str | Path] | None = None) -> Typestore:
    """The ROS 2 Jazzy typestore plus the message packages in ``msg_dirs``.

    Parameters
    ----------
    msg_dirs : mapping of str to path, optional
        Package name to the folder of its ``.msg`` files.

    Returns
    -------
    Typestore
        A new store (``get_typestore`` hands out an independent copy per call).
    """
    typestore = get_typestore(Stores.ROS2_JAZZY)
    for package, msg_dir in (msg_dirs or {}).items():
        typestore.register(types_from_msg_dir(package, msg_dir))
    return typestore


# --------------------------------------------------------------------------------------------
# Writing


class _Sqlite3Storage(Sqlite3Writer):
    """rosbags' sqlite3 storage that can commit a batch with its metadata row."""

    def __init__(self, path: Path, compression: Any) -> None:
        super().__init__(path, compression)
        # Dirty pages stay in memory until the commit, so the .db3 file only changes while a
        # commit is in progress; otherwise a large batch could spill half-written pages into it.
        self.conn.execute("PRAGMA cache_spill=OFF")

    def commit(self, version: int, metadata: str) -> None:
        """Commit pending messages and the current metadata row in one transaction."""
        self.cursor.execute("DELETE FROM metadata")
        self.cursor.execute("INSERT INTO metadata(metadata_version, metadata) VALUES(?, ?)", (version, metadata))
        self.conn.commit()

    def close(self, version: int, metadata: str) -> None:
        # rosbags inserts its metadata row at close; drop the checkpoint's row so exactly one remains.
        self.cursor.execute("DELETE FROM metadata")
        super().close(version, metadata)


class _CommitInsteadOfClose:
    """Stands in for the storage while :meth:`CheckpointWriter.checkpoint` runs ``Writer.close``."""

    def __init__(self, storage: _Sqlite3Storage) -> None:
        self.storage = storage
        self.path = storage.path

    def close(self, version: int, metadata: str) -> None:
        self.storage.commit(version, metadata)


class CheckpointWriter(Writer):
    """rosbags rosbag2 ``Writer`` whose sqlite3 bags can be checkpointed while recording.

    Parameters
    ----------
    path : str or Path
        Bag directory to create; it must not exist.
    storage : str
        ``"sqlite3"`` (checkpoints supported) or ``"mcap"`` (written only at :meth:`close`).

    Raises
    ------
    ValueError
        If ``storage`` is not one of :data:`STORAGES`.
    """

    STORAGE_PLUGINS = {StoragePlugin.SQLITE3: _Sqlite3Storage, StoragePlugin.MCAP: McapWriter}

    def __init__(self, path: str | Path, storage: str = "sqlite3") -> None:
        if storage not in STORAGES:
            raise ValueError(f"CheckpointWriter.storage must be one of {STORAGES}, got {storage!r}")
        plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
        super().__init__(path, version=Writer.VERSION_LATEST, storage_plugin=plugin)

    @property
    def can_checkpoint(self) -> bool:
        """Whether :meth:`checkpoint` is available (sqlite3 storage)."""
        return self.storage_plugin == StoragePlugin.SQLITE3

    def checkpoint(self) -> None:
        """Make everything written so far durable: a readable bag even if the process dies next.

        Commits the pending messages together with the metadata row, then replaces
        ``metadata.yaml`` atomically; both are exactly what :meth:`close` would write now.

        Raises
        ------
        RuntimeError
            If the bag is not open or its storage is MCAP (a valid MCAP file needs its footer).
        """
        if not self.can_checkpoint:
            raise RuntimeError("checkpoint needs the sqlite3 storage; MCAP is only complete after close()")
        storage = self.storage
        if storage is None:
            raise RuntimeError(f"bag {self.path} is not open")
        # Writer.close() builds the metadata and writes metadata.yaml after handing the metadata
        # to the storage; with the stand-in, "close the storage" becomes "commit the batch", so the
        # metadata file is rosbags' own format and never counts a message the database lacks.
        # This leans on Writer.close of the pinned rosbags (0.11.9); tests/test_bag.py guards it.
        self.storage = _CommitInsteadOfClose(storage)
        try:
            self.close()
        finally:
            self.storage = storage

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far, by topic."""
        return {c.topic: self.counts[c.id] for c in self.connections}


# --------------------------------------------------------------------------------------------
# Recovery and reading


def recover(path: str | Path) -> list[Path]:
    """Roll back what a killed writer left half-committed in a sqlite3 bag.

    A writer killed during a commit leaves a hot rollback journal next to the ``.db3`` file;
    rosbags reads databases as immutable and would not apply it. Opening the database once
    read-write makes SQLite restore the last committed state. Needs write access to the bag.

    Parameters
    ----------
    path : str or Path
        Bag directory or ``.db3`` file.

    Returns
    -------
    list of Path
        The databases that had a commit in progress rolled back (empty when there was none).
    """
    path = Path(path)
    databases = sorted(path.glob("*.db3")) if path.is_dir() else [path]
    rolled_back = []
    for db in databases:
        journal = db.with_name(db.name + "-journal")
        if journal.exists():
            conn = sqlite3.connect(db)
            try:
                conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
            finally:
                conn.close()
            # SQLite deletes a hot journal once rolled back; one of a transaction that never
            # reached its commit is not hot (the database file is untouched) and stays, harmless.
            if not journal.exists():
                rolled_back.append(db)
    return rolled_back


@dataclass(frozen=True)
class TopicData:
    """All messages of one topic, one numpy column per leaf field.

    Parameters
    ----------
    msgtype : str
        Message type, e.g. ``"ebrake_msgs/msg/WheelStates"``.
    receive_time_ns : np.ndarray
        (N,) int64: time the recorder received each message, ns since the Unix epoch (wall clock).
    fields : dict of str to np.ndarray
        Flattened field path (``"header.stamp"``, ``"angular_rate"``) to its values over the N
        messages: (N,) for a scalar, (N, k) for a fixed array of k primitives, float64 seconds for
        ``builtin_interfaces`` Time and Duration, str for strings, object arrays (N,) for
        sequences and arrays of messages.
    """

    msgtype: str
    receive_time_ns: np.ndarray
    fields: dict[str, np.ndarray]

    @property
    def count(self) -> int:
        """Number of messages."""
        return len(self.receive_time_ns)


@dataclass(frozen=True)
class BagData:
    """A bag read back into memory.

    Parameters
    ----------
    path : Path
        The bag read.
    topics : dict of str to TopicData
        Every topic of the bag (or of the requested subset), messages in receive order.
    """

    path: Path
    topics: dict[str, TopicData]

    @property
    def fields(self) -> dict[str, dict[str, np.ndarray]]:
        """Topic to flattened field path to values."""
        return {name: data.fields for name, data in self.topics.items()}

    @property
    def counts(self) -> dict[str, int]:
        """Topic to number of messages."""
        return {name: data.count for name, data in self.topics.items()}

    @property
    def types(self) -> dict[str, str]:
        """Topic to message type."""
        return {name: data.msgtype for name, data in self.topics.items()}

    def __getitem__(self, topic: str) -> dict[str, np.ndarray]:
        return self.topics[topic].fields


@dataclass(frozen=True)
class _Column:
    attrs: tuple[str, ...]
    kind: str  # "scalar", "time", "array" (fixed primitives) or "object"
    dtype: Any
    size: int = 0

    @property
    def path(self) -> str:
        return ".".join(self.attrs)


def _columns(typestore: Typestore, msgtype: str, attrs: tuple[str, ...] = ()) -> list[_Column]:
    columns = []
    for name, (node, spec) in typestore.fielddefs[msgtype][1]:
        here = (*attrs, name)
        if node == Nodetype.BASE:
            columns.append(_Column(here, "scalar", _DTYPES[spec[0]]))
        elif node == Nodetype.NAME and spec in TIME_TYPES:
            columns.append(_Column(here, "time", np.float64))
        elif node == Nodetype.NAME:
            columns.extend(_columns(typestore, spec, here))
        elif node == Nodetype.ARRAY and spec[0][0] == Nodetype.BASE:
            columns.append(_Column(here, "array", _DTYPES[spec[0][1][0]], spec[1]))
        else:  # sequences, arrays of messages: no fixed shape, kept per message
            columns.append(_Column(here, "object", object))
    return columns


def _get(msg: Any, attrs: tuple[str, ...]) -> Any:
    for attr in attrs:
        msg = getattr(msg, attr)
    return msg


def _stack(column: _Column, values: list[Any]) -> np.ndarray:
    if column.kind == "time":
        return np.array([v.sec + 1e-9 * v.nanosec for v in values], dtype=np.float64)
    if column.kind == "array":
        return np.array(values, dtype=column.dtype).reshape(len(values), column.size)
    if column.kind == "object":
        out = np.empty(len(values), dtype=object)
        out[:] = values
        return out
    return np.array(values, dtype=column.dtype)


def _sources(path: Path) -> Path:
    """What rosbags should open: the directory, or its storage file when metadata.yaml is missing."""
    if path.is_dir() and not (path / "metadata.yaml").exists():
        files = sorted(path.glob("*.db3")) + sorted(path.glob("*.mcap"))
        if len(files) != 1:
            raise FileNotFoundError(f"{path} has no metadata.yaml and not exactly one storage file: {files}")
        return files[0]
    return path


@contextmanager
def _open(path: Path, topics: Iterable[str] | None) -> Iterator[tuple[AnyReader, list[Connection], dict[str, str]]]:
    recover(path)
    wanted = None if topics is None else set(topics)
    with AnyReader([_sources(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        types: dict[str, str] = {}
        for c in connections:
            if types.setdefault(c.topic, c.msgtype) != c.msgtype:
                raise ValueError(f"{path}: topic {c.topic} has two types, {types[c.topic]} and {c.msgtype}")
        yield reader, connections, types


def bag_topics(path: str | Path) -> dict[str, str]:
    """Topic to message type of every topic in a bag."""
    with _open(Path(path), None) as (_, _, types):
        return types


def iter_messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """Deserialized messages of a bag in receive order.

    Parameters
    ----------
    path : str or Path
        Bag directory (or a single ``.db3``/``.mcap`` file).
    topics : iterable of str, optional
        Topics to read; all when omitted.

    Yields
    ------
    tuple of (str, int, message)
        Topic, receive time (ns since the Unix epoch) and the rosbags message object.
    """
    with _open(Path(path), topics) as (reader, connections, _):
        for connection, timestamp, raw in reader.messages(connections=connections):
            yield connection.topic, timestamp, reader.deserialize(raw, connection.msgtype)


def read_bag(path: str | Path, topics: Iterable[str] | None = None) -> BagData:
    """Read a rosbag2 bag (sqlite3 or MCAP) into numpy arrays per topic and field.

    Message definitions come from the bag itself (rosbag2 stores them with each topic), with
    the Jazzy typestore as fallback. A bag left by a killed recorder is first recovered
    (:func:`recover`); its message counts are those of the data, which may exceed what its
    ``metadata.yaml`` last acknowledged.

    Parameters
    ----------
    path : str or Path
        Bag directory (or a single ``.db3``/``.mcap`` file).
    topics : iterable of str, optional
        Topics to read; all when omitted. Requested topics absent from the bag are absent
        from the result.

    Returns
    -------
    BagData
        Per topic: message type, receive times and flattened fields.
    """
    path = Path(path)
    with _open(path, topics) as (reader, connections, types):
        columns = {topic: _columns(reader.typestore, msgtype) for topic, msgtype in types.items()}
        values: dict[str, list[list[Any]]] = {topic: [[] for _ in columns[topic]] for topic in types}
        stamps: dict[str, list[int]] = {topic: [] for topic in types}
        for connection, timestamp, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            stamps[connection.topic].append(timestamp)
            for column, sink in zip(columns[connection.topic], values[connection.topic], strict=True):
                sink.append(_get(msg, column.attrs))
    return BagData(
        path,
        {
            topic: TopicData(
                msgtype,
                np.array(stamps[topic], dtype=np.int64),
                {c.path: _stack(c, v) for c, v in zip(columns[topic], values[topic], strict=True)},
            )
            for topic, msgtype in types.items()
        },
    )


def acknowledged_counts(path: str | Path) -> dict[str, int]:
    """Messages per topic that the ``metadata.yaml`` of a bag counts (what a recorder acknowledged).

    Returns an empty dict while the bag has no ``metadata.yaml`` yet.
    """
    meta = Path(path) / "metadata.yaml"
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
    except FileNotFoundError:
        return {}
    return {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
