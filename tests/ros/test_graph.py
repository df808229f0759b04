"""The whole graph, run through the orchestration users run (API and command), against the in-process loop."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ebrake_bringup.bag_result import result_from_bag
from ebrake_bringup.closed_loop import run_closed_loop
from ebrake_bringup.graph_run import GraphRunConfig, NodeFailedError
from ebrake_bringup.orchestrator import run_graph
from ebrake_common.aircraft import load_aircraft
from ebrake_controller.parameters import load_controller_config
from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"


def _children_of(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def test_graph_equals_in_process_loop(tmp_path):
    """Same scenario and seed: the graph's stopping distance equals the in-process one within 0.5 %."""
    run = run_graph(GraphRunConfig(scenario="WD", out_dir=tmp_path, policy="mlp", seed=3))
    assert run.final_status is not None and run.final_status.missed_steps == 0
    graph = result_from_bag(run.bag, "mlp", "WD", 3)
    pipeline = EstimatorPipeline(load_predictor(), load_aircraft())
    local = run_closed_loop("WD", load_controller_config(policy="mlp"), pipeline, seed=3)
    gap = abs(graph.landing.stopping_distance - local.landing.stopping_distance) / local.landing.stopping_distance
    assert gap < 0.005, (graph.landing.stopping_distance, local.landing.stopping_distance)
    # Every plant step was answered by a command and recorded.
    assert len(graph.landing.step) == len(local.landing.step)


def test_graph_with_the_probe_equals_in_process_to_the_bit(tmp_path):
    """The probe's dither and offset live in the controller core: the graph and the loop brake alike, to the bit
    (same machine, same run), on a runway off the estimator's family where the offset moves; the tire evidence
    the estimator node publishes on /friction_estimate is the in-process pipeline's, tick for tick."""
    run = run_graph(GraphRunConfig(scenario="OffSplit", out_dir=tmp_path, policy="probe", seed=0))
    pipeline = EstimatorPipeline(load_predictor(), load_aircraft())
    loop = run_closed_loop("OffSplit", load_controller_config(policy="probe"), pipeline, seed=0)
    local = loop.landing
    status = run.final_status
    assert (float(status.stopping_distance), float(status.stopping_time)) == (
        local.stopping_distance,
        local.stopping_time,
    )
    graph = result_from_bag(run.bag, "probe", "OffSplit", 0).estimates
    rows = np.searchsorted(loop.estimates.step, graph.step)
    assert len(graph) > 0.9 * len(loop.estimates) and np.array_equal(loop.estimates.step[rows], graph.step)
    assert graph.contradicted.any(), "OffSplit under the probe: the tire contradicts the estimate"
    for field in ("peak_low", "peak_high", "contradicted"):
        assert np.array_equal(getattr(graph, field), getattr(loop.estimates, field)[rows]), field


def test_failing_node_is_named_and_nothing_is_left(tmp_path):
    before = set(_children_of(os.getpid()))
    with pytest.raises(NodeFailedError) as info:
        run_graph(
            GraphRunConfig(
                scenario="dry",
                out_dir=tmp_path,
                estimator_params={"model_path": str(tmp_path / "missing.pt")},
                startup_timeout=20.0,
            )
        )
    assert info.value.node == "estimator"
    assert "missing.pt" in str(info.value)
    assert set(_children_of(os.getpid())) <= before


def test_command_runs_a_landing_and_writes_its_report(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, str(SCRIPTS / "run_landing.py"), "--scenario", "dry", "--policy", "fixed", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    for name in ("metrics.json", "report.md", "estimate.png", "slip_friction.png", "speed_distance.png"):
        assert (out / name).is_file(), name


def test_ctrl_c_stops_every_node_and_exits_non_zero(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, str(SCRIPTS / "run_landing.py"), "--scenario", "DSW", "--out", str(tmp_path / "run")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while not (tmp_path / "run" / "bag").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)  # let the roll start
    children = _children_of(proc.pid)
    assert children, "orchestrator started no node"
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr[-2000:]
    assert "interrupted" in stderr
    for pid in children:
        assert not Path(f"/proc/{pid}").exists() or Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z", pid
