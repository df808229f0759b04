"""plot_probe.py refuses a wrong argument at once, never writes into an earlier run, and writes its figure."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "plot_probe.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=300)


def test_wrong_arguments_are_one_line_and_status_2(tmp_path):
    done = _run("--scenario", "Nope", "--out", str(tmp_path / "a"))
    assert done.returncode == 2 and "--scenario: unknown scenario 'Nope'" in done.stderr, done.stderr
    done = _run("--actuator", "warp", "--out", str(tmp_path / "a"))
    assert done.returncode == 2 and "--actuator" in done.stderr and "slow" in done.stderr, done.stderr
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    (earlier / "keep.txt").write_text("an earlier result")
    done = _run("--out", str(earlier))
    assert done.returncode == 2 and "not an empty folder" in done.stderr, done.stderr
    assert (earlier / "keep.txt").read_text() == "an earlier result"
    assert not (tmp_path / "a").exists()


def test_it_writes_the_figure_and_the_distances(tmp_path):
    out = tmp_path / "run"
    done = _run("--scenario", "OffSplit", "--actuator", "fast", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert (out / "probe.png").stat().st_size > 10_000
    rows = {line.split("|")[1].strip(): line for line in (out / "summary.md").read_text().splitlines()[4:]}
    assert set(rows) == {"oracle", "mlp", "probe"}
    distance = {p: float(rows[p].split("|")[2]) for p in rows}
    assert distance["oracle"] < distance["probe"] < distance["mlp"], distance  # off family: the probe helps
