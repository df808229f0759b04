"""Writing many serialized messages into a rosbag2 bag with one call, and cheap checkpoints (pure: no rclpy).

``rosbags.rosbag2.Writer.write`` does a linear search of the connection list and one ``execute``
per message; the recorder writes thousands per second, so it inserts each batch with one
``executemany`` and updates the writer's counters once (docs/recording.md, "Throughput").

A checkpoint makes rosbags render the bag's metadata twice with ruamel.yaml (``metadata.yaml``
and the metadata row), ten times a second while recording, a CPU cost the lockstep nodes would
share (docs/recording.md, "Throughput"). Between two
added connections those texts differ only in their numbers, so :class:`BatchWriter` has
rosbags render them once with placeholder numbers and fills the real ones in.
"""

from __future__ import annotations

import re
import tempfile
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from operator import itemgetter
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.errors import WriterError

from ebrake_bringup.bag import CheckpointWriter

_INSERT = "INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, ?)"
"""rosbags' own statement (``Sqlite3Writer.write``), so the rows are exactly what it would store."""

# Placeholders: 18 digits, unlike any other number of the metadata (QoS depths, seconds, ...).
_COUNT = 111_111_111_111_110_000
"""Placeholder message count of connection index k: ``_COUNT + k``."""
_START = 222_222_222_222_222_222
_DURATION = 333_333_333_333_333_333
_NUMBER = re.compile(r"\d+")


@dataclass(frozen=True)
class _MetadataTemplate:
    """What ``Writer.close`` renders for a set of connections, with placeholder numbers."""

    connections: int
    yaml_text: str
    row_text: str

    def fill(self, counts: Sequence[int], start: int, duration: int) -> tuple[str, str]:
        values = {str(_COUNT + k): str(n) for k, n in enumerate(counts)}
        # Writer.close sums the counts itself; with one connection the sum is that count's placeholder.
        values[str(len(counts) * _COUNT + sum(range(len(counts))))] = str(sum(counts))
        values[str(_START)], values[str(_DURATION)] = str(start), str(duration)

        def number(match: re.Match[str]) -> str:
            return values.get(match[0], match[0])

        return _NUMBER.sub(number, self.yaml_text), _NUMBER.sub(number, self.row_text)


class _CaptureRow:
    """Stands in for the storage while ``Writer.close`` renders a template: keeps the row, writes nothing."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.row_text = ""

    def close(self, version: int, metadata: str) -> None:
        self.row_text = metadata


class BatchWriter(CheckpointWriter):
    """:class:`CheckpointWriter` that writes a batch of messages at once and checkpoints without re-rendering YAML.

    The bag on disk, ``metadata.yaml`` and the metadata row included, is byte for byte what
    :class:`CheckpointWriter` writes (``tests/ros/test_recorder.py`` compares them).

    Parameters
    ----------
    path : str or Path
        Bag directory to create; it must not exist.
    storage : str
        ``"sqlite3"`` or ``"mcap"``.
    """

    def __init__(self, path: str | Path, storage: str = "sqlite3") -> None:
        super().__init__(path, storage)
        self._template: _MetadataTemplate | None = None

    def checkpoint(self) -> None:
        """Make everything written so far durable; the same commit and ``metadata.yaml`` as :class:`CheckpointWriter`.

        Raises
        ------
        RuntimeError
            If the bag is not open or its storage is MCAP.
        """
        storage = self.storage
        if storage is None or not self.can_checkpoint:
            super().checkpoint()  # raises the reason
            return
        if self._template is None or self._template.connections != len(self.connections):
            self._template = self._render_template()
        yaml_text, row_text = self._template.fill(
            [self.counts[c.id] for c in self.connections],
            self.min_timestamp,
            max(0, self.max_timestamp - self.min_timestamp),
        )
        # As CheckpointWriter.checkpoint: the commit first, then metadata.yaml atomically (Writer.close's way).
        storage.commit(self.version, row_text)
        tmp = self.metapath.with_suffix(".yaml.tmp")
        tmp.write_text(yaml_text, "utf8")
        tmp.replace(self.metapath)

    def _render_template(self) -> _MetadataTemplate:
        saved = self.storage, self.metapath, self.counts, self.min_timestamp, self.max_timestamp
        capture = _CaptureRow(self.storage.path)
        with tempfile.TemporaryDirectory() as scratch:
            self.storage, self.metapath = capture, Path(scratch) / "metadata.yaml"
            self.counts = {c.id: _COUNT + k for k, c in enumerate(self.connections)}
            self.min_timestamp, self.max_timestamp = _START, _START + _DURATION
            try:
                Writer.close(self)
                yaml_text = self.metapath.read_text("utf8")
            finally:
                self.storage, self.metapath, self.counts, self.min_timestamp, self.max_timestamp = saved
        return _MetadataTemplate(len(self.connections), yaml_text, capture.row_text)

    def write_rows(self, rows: Sequence[tuple[int, int, bytes]]) -> None:
        """Write ``(connection id, timestamp, data)`` rows, in order; the same bag as ``write`` for each.

        Parameters
        ----------
        rows : sequence of (int, int, bytes)
            Connection id (``Connection.id`` of an added connection), timestamp in ns since the
            Unix epoch, serialized message.

        Raises
        ------
        WriterError
            If the bag is not open or a row names a connection that was not added; nothing of
            the batch is written then.
        """
        if not rows:
            return
        if self.storage is None:
            raise WriterError("Bag was not opened.")
        per_connection = Counter(map(itemgetter(0), rows))
        unknown = per_connection.keys() - self.counts.keys()
        if unknown:
            raise WriterError(f"Tried to write to unknown connection ids {sorted(unknown)}.")
        if self.storage_plugin == StoragePlugin.SQLITE3 and self.compression_mode == CompressionMode.NONE:
            self.storage.cursor.executemany(_INSERT, rows)
            for connection_id, count in per_connection.items():
                self.counts[connection_id] += count
            timestamps = list(map(itemgetter(1), rows))
            self.min_timestamp = min(self.min_timestamp, min(timestamps))
            self.max_timestamp = max(self.max_timestamp, max(timestamps))
        else:  # MCAP (or a compressed bag): the storage takes one message per call anyway
            connections = {c.id: c for c in self.connections}
            for connection_id, timestamp, data in rows:
                self.write(connections[connection_id], timestamp, data)
