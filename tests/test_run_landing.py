"""run_landing.py never destroys results and rejects a wrong argument in one line, before anything starts."""

from __future__ import annotations

import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

import pytest

from ebrake_bringup.commands import run_landing

RUN_LANDING = Path(run_landing.__file__)


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(RUN_LANDING), *args], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--seed", "-1"], "--seed: must be >= 0"),
        (["--scenario", "NOPE"], "unknown scenario 'NOPE'"),
        (["--policy", "nope"], "invalid choice"),
        (["--timeout", "nan"], "--timeout: must be > 0"),
    ],
)
def test_a_wrong_argument_is_one_line_and_leaves_the_out_folder_alone(tmp_path, args, says):
    out = tmp_path / "results"
    out.mkdir()
    (out / "notes.txt").write_text("earlier work")
    done = _run(*args, "--out", str(out))
    assert done.returncode == 2
    assert says in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert (out / "notes.txt").read_text() == "earlier work"


def test_out_on_a_file_or_a_non_empty_folder_is_refused(tmp_path):
    afile = tmp_path / "report.txt"
    afile.write_text("x")
    done = _run("--out", str(afile))
    assert done.returncode == 2 and "not a folder" in done.stderr and len(done.stderr.splitlines()) == 1
    full = tmp_path / "full"
    full.mkdir()
    (full / "keep.md").write_text("keep")
    done = _run("--out", str(full))
    assert done.returncode == 2 and "not empty" in done.stderr and "--overwrite" in done.stderr
    assert (full / "keep.md").read_text() == "keep"


def test_out_where_no_folder_can_be_created_is_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    done = _run("--out", str(blocker / "sub" / "run"))
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr


def test_default_runs_get_fresh_folders_and_latest_follows(tmp_path, monkeypatch):
    monkeypatch.setattr(run_landing, "LANDING_ROOT", tmp_path / "landing")
    now = datetime(2026, 12, 17, 10, 0, 0, tzinfo=UTC)
    first = run_landing.prepare_out(None, overwrite=False, now=now)
    (first / "report.md").write_text("first")
    second = run_landing.prepare_out(None, overwrite=False, now=now)
    assert first != second and first.is_dir() and second.is_dir()
    assert (first / "report.md").read_text() == "first"
    assert (tmp_path / "landing" / "latest").resolve() == second.resolve()


def test_overwrite_replaces_only_an_earlier_runs_files(tmp_path):
    out = tmp_path / "run"
    (out / "bag").mkdir(parents=True)
    (out / "report.md").write_text("old")
    (out / "mine.txt").write_text("mine")
    assert run_landing.prepare_out(out, overwrite=True) == out
    assert sorted(p.name for p in out.iterdir()) == ["mine.txt"]
