"""One landing of a campaign, in-process or through the ROS graph, into one result row.

This is what a Dask worker runs. A landing that raises becomes a ``failed`` row with its error, so
a campaign goes on; only a dead worker loses a landing (Dask then runs it again elsewhere).

A graph landing runs the real node graph via the orchestrator (its own reserved ROS_DOMAIN_ID)
and then its in-process twin in the same worker, so the two are compared on the same machine:
``twin_equal`` is whether the stopping distances are equal to the last bit.
"""

from __future__ import annotations

import math
import os
import socket
import time
import traceback
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ebrake_bringup.campaign.parameters import Resolved, resolve
from ebrake_bringup.campaign.registry import scenario_file
from ebrake_bringup.campaign.spec import Landing, file_sha256
from ebrake_bringup.closed_loop import ClosedLoopResult, run_closed_loop
from ebrake_bringup.metrics import MetricSettings, RunMetrics, compute_metrics
from ebrake_common.aircraft import AircraftParams
from ebrake_controller.interfaces import STATUS_DEGRADED, STATUS_OK
from ebrake_estimator.pipeline import EstimatorPipeline, EstimatorSettings, load_predictor

STEADY_AFTER = 1.0
"""Time after touchdown from which the estimator's normalized sigma counts as steady, s (as scripts/campaign.py)."""
METRIC_COLUMNS = tuple(RunMetrics.__dataclass_fields__) + ("normalized_sigma_steady",)
"""Every figure of a row: compute_metrics' fields and the steady normalized sigma."""
RUNNERS = ("in_process", "graph")
GRAPH_INPUT_WAIT = 2.0
"""Controller ``input_wait`` of a graph landing, wall s: on a loaded machine an estimator tick (or the
estimator's start, 20 x this) may take long; in lockstep a longer wait changes no result, only what a run
tolerates before it treats an input as missing."""
GRAPH_LOCKSTEP_TIMEOUT = 5.0
"""Simulator ``lockstep_timeout`` of a graph landing, wall s (above GRAPH_INPUT_WAIT, so the controller's
answer comes before the simulator gives up on it)."""
GRAPH_STARTUP_TIMEOUT = 120.0
"""Wall bound on the discovery of each graph connection, s (node start-up takes tens of seconds on a loaded machine)."""
ERROR_CHARS = 2000
"""Longest error text kept in a failed row."""


@lru_cache(maxsize=2)
def _predictor(model: str, samples: int, window: int):
    """The MC-dropout predictor of a worker process, loaded once (torch at one thread)."""
    import torch

    torch.set_num_threads(1)
    return load_predictor(model, samples, window)


def _pipeline(model: str, aircraft: AircraftParams) -> EstimatorPipeline:
    settings = EstimatorSettings()
    return EstimatorPipeline(_predictor(model, settings.samples, settings.window), aircraft, settings)


def steady_normalized_sigma(result: ClosedLoopResult) -> float:
    """Median sigma / mean of the usable estimates after STEADY_AFTER s (NaN without any)."""
    est = result.estimates
    if est is None:
        return math.nan
    steady = (est.time >= STEADY_AFTER)[:, None] & np.isin(est.status, (STATUS_OK, STATUS_DEGRADED))
    return float(np.median(est.normalized_sigma[steady])) if steady.any() else math.nan


def _resolve(landing: Landing) -> Resolved:
    return resolve(landing.param_dict, landing.base_policy, landing.fixed_setpoint, landing.scenario_actuator)


def run_in_process(landing: Landing, model: str, resolved: Resolved | None = None) -> ClosedLoopResult:
    """The closed loop of ``landing`` in this process (the estimator runs for every policy, as in campaign.py)."""
    r = resolved if resolved is not None else _resolve(landing)
    return run_closed_loop(landing.scenario_source, r.controller_config, _pipeline(model, r.aircraft),
                           aircraft=r.aircraft, landing_config=r.landing, seed=landing.seed)  # fmt: skip


def _aircraft_file(resolved: Resolved, folder: Path) -> Path:
    """An aircraft file holding the landing's aircraft, actuator and sensors, for the graph's nodes."""
    aircraft = asdict(resolved.aircraft)
    doc = {"name": aircraft.pop("name"), "aircraft": aircraft,
           "actuator": asdict(resolved.landing.actuator), "sensors": asdict(resolved.landing.sensors)}  # fmt: skip
    path = folder / "aircraft.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def run_on_graph(landing: Landing, model: str, out_dir: Path, resolved: Resolved) -> tuple[ClosedLoopResult, int]:
    """The landing through the ROS graph (lockstep, recorded), rebuilt from its bag, and its missed steps."""
    from ebrake_bringup.bag_result import result_from_bag
    from ebrake_bringup.graph_run import GraphRunConfig
    from ebrake_bringup.orchestrator import run_graph

    out_dir.mkdir(parents=True, exist_ok=False)
    aircraft_file = str(_aircraft_file(resolved, out_dir))
    lc = resolved.landing
    sim = {"aircraft_file": aircraft_file, "sensor_noise": lc.sensor_noise, "stop_speed": lc.stop_speed,
           "max_time": lc.max_time, "rate_hz": lc.rate_hz, "lockstep_timeout": GRAPH_LOCKSTEP_TIMEOUT,
           "touchdown_speed": 0.0 if lc.touchdown_speed is None else lc.touchdown_speed}  # fmt: skip
    preset = landing.param_dict.get("actuator.preset")
    if preset is not None:
        sim["actuator"] = preset
    controller = {k: v for k, v in resolved.controller.items() if k != "policy"}
    config = GraphRunConfig(scenario=landing.scenario_source, out_dir=out_dir, policy=landing.base_policy,
                            seed=landing.seed, sim_params=sim, controller_params={**controller,
                            "aircraft_file": aircraft_file, "input_wait": GRAPH_INPUT_WAIT},
                            estimator_params={"model_path": model, "aircraft_file": aircraft_file},
                            startup_timeout=GRAPH_STARTUP_TIMEOUT)  # fmt: skip
    run = run_graph(config)
    if run.missing:
        # Metrics of a roll whose recording lacks steps would pass for another landing: a failed row instead.
        raise RuntimeError("bag incomplete: " + "; ".join(str(loss) for loss in run.missing.values()))
    missed = -1 if run.final_status is None else int(run.final_status.missed_steps)
    return result_from_bag(run.bag, landing.base_policy, landing.scenario, landing.seed), missed


def base_row(landing: Landing, runner: str, parameter_names: tuple[str, ...], context: dict[str, Any]) -> dict:
    """The columns every row has, whatever its outcome."""
    params = landing.param_dict
    return {
        "key": landing.key,
        "runner": runner,
        "status": "failed",
        "error": "",
        "scenario": landing.scenario,
        "scenario_source": landing.scenario_source,
        "policy": landing.policy,
        "base_policy": landing.base_policy,
        "fixed_setpoint": math.nan if landing.fixed_setpoint is None else landing.fixed_setpoint,
        "seed": landing.seed,
        "variant": landing.variant,
        **{f"param.{n}": params.get(n) for n in parameter_names},
        **dict.fromkeys(METRIC_COLUMNS, math.nan),
        "reason": "",
        "steps": 0,
        "twin_stopping_distance": math.nan,
        "twin_equal": None,
        "graph_missed_steps": None,
        "wall_s": math.nan,
        "cpu_s": math.nan,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "code_commit": context.get("code_commit", ""),
        "model_sha256": context.get("model_sha256", "")[:16],
        "finished_at": "",
    }


def run_landing(
    landing: Landing, runner: str, parameter_names: tuple[str, ...], context: dict[str, Any], out_dir: str
) -> dict:
    """One result row of ``landing`` (never raises for a failing landing: the row says ``failed``).

    Parameters
    ----------
    landing : Landing
        What to run.
    runner : str
        ``in_process`` or ``graph`` (one of RUNNERS).
    parameter_names : tuple of str
        The campaign's parameter columns.
    context : dict
        ``model`` (artifact path), ``model_sha256``, ``code_commit``.
    out_dir : str
        Campaign folder (graph runs keep their bags and logs under ``graph/``).
    """
    row = base_row(landing, runner, parameter_names, context)
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        if runner not in RUNNERS:
            raise ValueError(f"runner must be one of {RUNNERS}, got {runner!r}")
        model = context["model"]
        if file_sha256(model)[:16] != row["model_sha256"]:
            raise RuntimeError(f"model artifact {model!r} changed since the campaign was expanded")
        if file_sha256(scenario_file(landing.scenario_source)) != landing.scenario_sha:
            raise RuntimeError(f"scenario file of {landing.scenario_source!r} changed since the campaign was expanded")
        resolved = _resolve(landing)
        if runner == "graph":
            attempt = f"{landing.key}-{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}"
            result, row["graph_missed_steps"] = run_on_graph(
                landing, model, Path(out_dir) / "graph" / attempt, resolved
            )
            twin = run_in_process(landing, model, resolved)
            row["twin_stopping_distance"] = float(twin.landing.stopping_distance)
            row["twin_equal"] = bool(result.landing.stopping_distance == twin.landing.stopping_distance)
        else:
            result = run_in_process(landing, model, resolved)
        metrics = compute_metrics(result, MetricSettings())
        row.update(metrics.as_dict())
        row["normalized_sigma_steady"] = steady_normalized_sigma(result)
        row.update(status="ok", reason=str(result.landing.reason), steps=int(len(result.landing)))
    except Exception as exc:
        text = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        row["error"] = text[:ERROR_CHARS]
    row["wall_s"] = time.perf_counter() - wall
    row["cpu_s"] = time.process_time() - cpu
    row["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    return row
