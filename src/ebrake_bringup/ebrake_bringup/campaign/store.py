"""Result rows on disk, content-addressed by landing key: part files, then a merged Parquet and CSV.

Layout of a campaign folder::

    parts/part-<time>-<id>.parquet   rows as they finished, one file per flushed batch
    results.parquet, results.csv     every part merged, one row per (key, runner)
    .lock                            held (flock) while a campaign writes here

A part is written to a temporary name, flushed to disk and renamed into ``parts/``: a killed
campaign leaves whole parts or none, so a written row is never lost or half-written. Parts are
never deleted or rewritten. The merge keeps one row per (key, runner): an ``ok`` row over a
``failed`` one (a retried landing), else the earliest.
"""

from __future__ import annotations

import csv
import fcntl
import math
import os
import time
import uuid
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import IO

import pyarrow as pa
import pyarrow.parquet as pq

PARTS = "parts"
PARQUET = "results.parquet"
CSV = "results.csv"
LOCK = ".lock"


class CampaignLockedError(RuntimeError):
    """Another campaign is writing into the same folder."""


def _write_atomic(path: Path, write) -> None:
    """``write(handle)`` into a temporary file next to ``path``, fsync, then rename over ``path``."""
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        with open(tmp, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _cell(value: object) -> object:
    """CSV text of a value: floats in Python's exact repr (``nan``, ``inf``), None empty."""
    if value is None:
        return ""
    if isinstance(value, float):
        return (
            repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else ("inf" if value > 0 else "-inf"))
        )
    return value


class ResultStore:
    """The rows of one campaign folder.

    Parameters
    ----------
    folder : Path
        Campaign output folder (created).
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.parts = self.folder / PARTS
        self.parts.mkdir(parents=True, exist_ok=True)
        self._lock: IO | None = None

    def lock(self) -> None:
        """Hold the folder's lock until :meth:`unlock` (or exit).

        Raises
        ------
        CampaignLockedError
            If another process holds it.
        """
        handle = open(self.folder / LOCK, "a")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            raise CampaignLockedError(f"another campaign is writing into {self.folder} (it holds {LOCK})") from None
        self._lock = handle

    def unlock(self) -> None:
        """Release the lock."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def part_files(self) -> list[Path]:
        """Finished part files, oldest first."""
        return sorted(self.parts.glob("part-*.parquet"))

    def write_part(self, rows: Sequence[dict]) -> Path | None:
        """Write ``rows`` as one new part file (atomically); None if there are none."""
        if not rows:
            return None
        table = pa.Table.from_pylist(list(rows))
        name = f"part-{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}-{uuid.uuid4().hex[:12]}.parquet"
        path = self.parts / name
        _write_atomic(path, lambda handle: pq.write_table(table, handle))
        return path

    def rows(self) -> list[dict]:
        """Every row of every part, in part order."""
        out: list[dict] = []
        for path in self.part_files():
            out.extend(pq.read_table(path).to_pylist())
        return out

    def finished(self, include_failed: bool = True) -> set[tuple[str, str]]:
        """(key, runner) of the landings that have a row (``ok``, or also ``failed`` ones)."""
        done: set[tuple[str, str]] = set()
        for path in self.part_files():
            table = pq.read_table(path, columns=["key", "runner", "status"]).to_pydict()
            for key, runner, status in zip(table["key"], table["runner"], table["status"], strict=True):
                if include_failed or status == "ok":
                    done.add((key, runner))
        return done

    def merge(self) -> list[dict]:
        """Write results.parquet and results.csv from every part; return the merged rows (sorted by key, runner)."""
        best: dict[tuple[str, str], dict] = {}
        for row in self.rows():
            ident = (row["key"], row["runner"])
            kept = best.get(ident)
            if kept is None or (kept["status"] != "ok" and row["status"] == "ok"):
                best[ident] = row
        merged = [best[k] for k in sorted(best)]
        columns = _columns(merged)
        merged = [{c: row.get(c) for c in columns} for row in merged]
        if merged:
            table = pa.Table.from_pylist(merged)
            _write_atomic(self.folder / PARQUET, lambda handle: pq.write_table(table, handle))
        _write_atomic(self.folder / CSV, lambda handle: _write_csv(handle, columns, merged))
        return merged


def _columns(rows: Iterable[dict]) -> list[str]:
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    return list(columns)


def _write_csv(handle, columns: list[str], rows: list[dict]) -> None:
    import io

    text = io.StringIO(newline="")
    writer = csv.writer(text)
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in columns])
    handle.write(text.getvalue().encode())
