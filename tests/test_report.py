"""The landing report: strict JSON, true wording of the end of the roll, one figure size, titles that name the run."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image
import pytest

from ebrake_bringup.closed_loop import run_closed_loop
from ebrake_bringup.report import write_report
from ebrake_controller.parameters import load_controller_config


def _refuse(token: str) -> float:
    raise ValueError(f"non-strict JSON token {token}")


@pytest.fixture(scope="module")
def result():
    return run_closed_loop("DW", load_controller_config(policy="fixed", fixed_setpoint=0.12), actuator="slow")


@pytest.fixture(scope="module")
def report(tmp_path_factory, result) -> Path:
    out = tmp_path_factory.mktemp("report")
    write_report(result, out)
    return out


def test_metrics_json_is_strict_and_names_the_run(report):
    doc = json.loads((report / "metrics.json").read_text(), parse_constant=_refuse)
    assert (doc["scenario"], doc["policy"], doc["actuator"]) == ("DW", "fixed", "slow")
    assert doc["metrics"]["estimate_rmse"] is None  # no estimator: NaN is written as null
    assert doc["metrics"]["stop_speed"] == 5.0 and isinstance(doc["metrics"]["tire_safe"], bool)
    (change,) = [t for t in doc["transitions"] if t["wheel"] == 0]
    assert (change["old_surface"], change["new_surface"], change["high_to_low"]) == ("dry", "wet", True)
    assert "per wheel" in doc["lock_accounting"]


def test_report_says_the_roll_ends_at_the_stop_speed_not_at_a_standstill(report):
    text = (report / "report.md").read_text()
    assert "End of roll: the ground speed reached the stop speed 5 m/s" in text
    assert "not to a standstill" in text and "End of roll: stopped" not in text
    assert "distance to the stop speed" in text and "Tire safety: **" in text
    assert "| left |" in text and "dry -> wet" in text


def test_every_figure_has_the_same_size(report):
    shapes = {name: matplotlib.image.imread(report / name).shape for name in
              ("estimate.png", "slip_friction.png", "speed_distance.png")}  # fmt: skip
    assert len(set(shapes.values())) == 1, shapes


def test_a_report_of_an_incomplete_bag_says_first_what_it_lacks(report, result, tmp_path):
    assert "Incomplete recording" not in (report / "report.md").read_text()
    lost = "/ground_truth: 404 of 2501 missing (steps 2097-2500)"
    write_report(result, tmp_path, {"missing_from_bag": lost}, missing=[lost])
    text = (tmp_path / "report.md").read_text()
    assert text.index("**Incomplete recording**") < text.index("| metric | value | unit |")
    assert f"- {lost}\n" in text
