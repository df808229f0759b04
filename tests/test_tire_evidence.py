"""scripts/tire_evidence.py: its figures on a table of known counts, and its argument checks."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tire_evidence

SCRIPT = Path(tire_evidence.__file__)


def test_figures_count_detections_false_alarms_coverage_and_width():
    truth = np.array([0.10, 0.10, 0.10, 0.10, 0.20])
    table = {
        "estimate": np.array([0.10, 0.15, 0.13, 0.10, 0.10]),  # wrong: the 2nd, 3rd and 5th (|error| > 0.02)
        "truth": truth,
        "low": np.array([0.0, 0.12, 0.0, 0.05, 0.15]),
        "high": np.array([1.0, 1.0, 1.0, 0.12, 0.30]),
        "contradicted": np.array([False, True, False, False, True]),
        "out_of_distribution": np.array([False, False, False, True, False]),
    }
    table["either"] = table["contradicted"] | table["out_of_distribution"]
    f = tire_evidence.figures(table, 0.02)
    assert (f["estimates"], f["wrong"]) == (5, 3)
    assert f["tire_detection"] == pytest.approx(2 / 3) and f["tire_false_alarm"] == 0.0
    assert f["ood_detection"] == 0.0 and f["ood_false_alarm"] == pytest.approx(1 / 2)
    assert f["either_detection"] == pytest.approx(2 / 3) and f["either_false_alarm"] == pytest.approx(1 / 2)
    # Informative: rows 2, 4, 5; lambda* inside on rows 4 and 5 (row 2 claims lambda* > 0.12, truth 0.10).
    assert f["informative"] == pytest.approx(3 / 5) and f["coverage"] == pytest.approx(2 / 3)
    assert f["width"] == pytest.approx(np.median([0.07, 0.15]))


def test_figures_of_a_table_without_wrong_estimates_leave_detection_undefined():
    table = {key: np.array([0.1]) for key in ("estimate", "truth")}
    table.update(low=np.zeros(1), high=np.ones(1))
    table.update({name: np.zeros(1, dtype=bool) for name in ("contradicted", "out_of_distribution", "either")})
    f = tire_evidence.figures(table, 0.02)
    assert math.isnan(f["tire_detection"]) and f["tire_false_alarm"] == 0.0 and math.isnan(f["coverage"])


@pytest.mark.parametrize(
    ("args", "named"),
    [(["--policies", "fastest"], "--policies"), (["--scenarios", "Mars"], "--scenarios"),
     (["--tolerance", "0"], "--tolerance"), (["--seeds", "-1"], "--seeds")],
)  # fmt: skip
def test_a_wrong_argument_is_one_line_and_exit_status_2(tmp_path, args, named):
    done = subprocess.run([sys.executable, str(SCRIPT), "--out", str(tmp_path / "new"), *args],
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2
    assert named in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "new").exists()


def test_a_folder_with_results_is_refused(tmp_path):
    (tmp_path / "results.json").write_text("[]")
    done = subprocess.run([sys.executable, str(SCRIPT), "--out", str(tmp_path)], capture_output=True, text=True,
                          timeout=60)  # fmt: skip
    assert done.returncode == 2 and "nothing is replaced" in done.stderr
    assert (tmp_path / "results.json").read_text() == "[]"
