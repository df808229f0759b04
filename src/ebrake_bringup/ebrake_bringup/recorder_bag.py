"""The recorder's open bag: what was taken since the last commit, written and acknowledged in batches."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from contextlib import suppress
from dataclasses import dataclass, field

from rosbags.interfaces import Qos

from ebrake_bringup.bag_batch import BatchWriter
from ebrake_bringup.raw_waiter import Row
from ebrake_bringup.recorder_config import RecorderConfig


@dataclass
class BagStatus:
    """Counters of the bag, by topic.

    Parameters
    ----------
    written : Counter
        Messages handed to the storage.
    acknowledged : dict of str to int
        Messages counted by the ``metadata.yaml`` on disk (durable).
    """

    written: Counter[str] = field(default_factory=Counter)
    acknowledged: dict[str, int] = field(default_factory=dict)


class RecorderBag:
    """The open bag and the messages taken since the last commit.

    Everything happens in the recording thread, between two takes, so no queue or lock sits
    between taking and writing: a commit (its fsync included) only delays the next take, while
    DDS keeps what arrives in the subscriptions' histories (``RecorderConfig.depth``).
    """

    def __init__(self, config: RecorderConfig, say: Callable[[str], None]) -> None:
        self.config = config
        self.say = say
        self.rows: list[Row] = []
        """Taken, not yet written: (connection id, reception time in ns, CDR bytes)."""
        self.status = BagStatus()
        self.next_commit = 0.0
        self.error: Exception | None = None
        """Why writing failed, if it did."""
        self._writer = BatchWriter(config.out, config.storage)
        self._last_said, self._last_total = -1.0, 0

    def open(self) -> None:
        """Create the bag (raises RuntimeError if it cannot be written)."""
        self._guarded(self._writer.open)
        if self._writer.can_checkpoint:
            # A metadata.yaml from the first moment on: the directory is a bag even if killed now.
            self._guarded(self._writer.checkpoint)
        self.next_commit = time.monotonic() + self.config.commit_period

    def add_topic(self, name: str, msgtype: str, msgdef: str, rihs01: str, offered: list[Qos]) -> int:
        """Add a connection; returns its id, the key of the topic's rows."""
        connection = self._writer.add_connection(
            name, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=offered
        )
        return connection.id

    def tick(self) -> None:
        """Once per commit period: write the taken rows in one transaction and acknowledge them."""
        now = time.monotonic()
        if now < self.next_commit:
            return
        self.next_commit = now + self.config.commit_period
        if self.rows:
            self._guarded(self._write)
            if self._writer.can_checkpoint:
                self._guarded(self._writer.checkpoint)
                self.status.acknowledged = self._writer.message_counts
        self._report(force=False)

    def close(self) -> None:
        """Write the rest and close the bag (metadata.yaml); after a failure, abort the storage instead.

        Raises
        ------
        RuntimeError
            If writing failed, now or before.
        """
        if self.error is None:
            with suppress(RuntimeError):  # kept in self.error
                self._guarded(self._write)
                self._guarded(self._writer.close)
        if self.error is not None:
            with suppress(Exception):
                self._writer.abort()
            raise RuntimeError(f"writing {self.config.out} failed") from self.error
        self.status.acknowledged = self._writer.message_counts
        self._report(force=True)

    def _write(self) -> None:
        rows, self.rows = self.rows, []
        self._writer.write_rows(rows)
        self.status.written = Counter(self._writer.message_counts)

    def _guarded(self, call: Callable[[], None]) -> None:
        try:
            call()
        except Exception as exc:  # disk full, read-only folder, ...: recording cannot go on
            self.error = exc
            raise RuntimeError(f"writing {self.config.out} failed") from exc

    def _report(self, force: bool) -> None:
        # Rate-limited, but a count that stopped growing is still printed once the period is over.
        # MCAP acknowledges only at the end; until then it tells what it wrote (not yet durable).
        durable = force or self.config.storage == "sqlite3"
        total = sum((self.status.acknowledged if durable else self.status.written).values())
        now = time.monotonic()
        if force or (total != self._last_total and now - self._last_said >= self.config.status_period):
            self._last_said, self._last_total = now, total
            self.say(f"{'acknowledged' if durable else 'written'} {total} messages")
