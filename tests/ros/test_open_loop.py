"""scripts/open_loop.py: the paper's open-loop experiment through the simulator and estimator nodes (short roll)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"
SHORT_ROLL_S = 3.0
"""Three cycles of the 1 Hz sinusoid: each one sweeps the slip from about 0.01 to lock-up and back."""


def test_open_loop_reproduces_the_papers_low_slip_claims(tmp_path):
    """Runs the command on a 3 s roll and checks its outputs and the behaviour section IV-A reports.

    Claims, both orderings with no threshold: the estimate is less accurate and its
    normalized sigma larger on windows at slip < 0.08 than at >= 0.08. The paper states the
    second (Fig. 3a); docs/estimator.md measures both on the wet road offline (RMSE 0.0046
    vs 0.0010, mean sigma ratio 2.11) and explains them by the curves of the family lying
    close together at low slip. The run itself must be lossless: every step answered, and
    the script checks that the recorded measurements reproduce the pair of every published estimate.
    """
    out = tmp_path / "open_loop"
    proc = subprocess.run(
        [sys.executable, str(SCRIPTS / "open_loop.py"), "--out", str(out), "--max-time", str(SHORT_ROLL_S)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    for name in ("metrics.json", "report.md", "fig3a_slip_friction.png", "fig3b_estimate.png"):
        assert (out / name).is_file(), name
    metrics = json.loads((out / "metrics.json").read_text())
    run = metrics["run"]
    assert run["reason"] == "max_time" and run["sim_time_s"] == SHORT_ROLL_S
    assert run["missed_steps"] == 0 and run["rejected_commands"] == 0
    # The sinusoid explored the curve: below 0.02 and past the peak into lock-up.
    assert metrics["plant"]["slip_min"] < 0.02 and metrics["plant"]["slip_max"] > 0.99
    for wheel in metrics["wheels"].values():
        assert wheel["status_counts"]["ok"] > 0
        assert wheel["low_slip"]["n"] > 0 and wheel["high_slip"]["n"] > 0
        assert wheel["high_slip"]["rmse"] < wheel["low_slip"]["rmse"]
        assert wheel["normalized_sigma"]["mean_low_slip"] > wheel["normalized_sigma"]["mean_high_slip"]
