"""Rebuild a closed-loop run from its rosbag2 recording, so the graph and the in-process
loop are reported and compared by the same code (``ebrake_bringup.metrics``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ebrake_bringup.bag import BagData, read_bag
from ebrake_bringup.closed_loop import NO_MODE, ClosedLoopResult, EstimateHistory
from ebrake_sim.landing import LandingResult

TOPICS = ("/ground_truth", "/ground_speed", "/wheel_states", "/brake_command", "/friction_estimate", "/sim_status")


def _by_step(fields: dict[str, np.ndarray], steps: np.ndarray) -> dict[str, np.ndarray]:
    """Rows of a per-step topic aligned to ``steps`` (the last message of a step wins, as in the plant)."""
    index = {int(k): i for i, k in enumerate(fields["step"])}
    missing = [int(k) for k in steps if int(k) not in index]
    if missing:
        raise ValueError(f"bag lacks steps {missing[:5]}{'...' if len(missing) > 5 else ''} on a per-step topic")
    rows = np.array([index[int(k)] for k in steps], dtype=np.intp)  # an index even when no step is asked for
    return {name: values[rows] for name, values in fields.items()}


NO_STATUS = "no status recorded"
"""End reason of a run whose bag holds no /sim_status (it failed before its first one reached the recorder)."""


def _end_of_roll(status: dict[str, np.ndarray]) -> tuple[str, float, float]:
    """End reason, stopping distance (m) and stopping time (s) of the latest recorded status; NaN without one."""
    if not len(status["step"]):
        return NO_STATUS, math.nan, math.nan
    last = int(np.argmax(status["step"]))
    return str(status["reason"][last]), float(status["stopping_distance"][last]), float(status["stopping_time"][last])


def _estimates(fields: dict[str, np.ndarray], step_time: dict[int, float]) -> EstimateHistory:
    # A run that ended early (a node failed) can hold estimates of steps past its last ground truth: not on the roll.
    ticks = np.array([k for k in np.unique(fields["step"]) if int(k) in step_time], dtype=fields["step"].dtype)
    shape = (len(ticks), 2)
    names = ("stamp", "optimal_slip", "sigma", "normalized_sigma", "ood_score")
    history = {name: np.full(shape, np.nan) for name in names}
    # Bags recorded before the tire evidence hold no bounds: the "nothing said" values.
    history["peak_low"], history["peak_high"] = np.zeros(shape), np.ones(shape)
    flagged = np.zeros(shape, dtype=bool)
    contradicted = np.zeros(shape, dtype=bool)
    has_bounds = "peak_low" in fields
    status = np.full(shape, -1, dtype=int)
    row_of = {int(k): i for i, k in enumerate(ticks)}
    for j in range(len(fields["step"])):
        if int(fields["step"][j]) not in row_of:
            continue
        row, wheel = row_of[int(fields["step"][j])], int(fields["wheel"][j])
        history["stamp"][row, wheel] = fields["header.stamp"][j]
        history["optimal_slip"][row, wheel] = fields["optimal_slip"][j]
        history["sigma"][row, wheel] = fields["sigma"][j]
        history["normalized_sigma"][row, wheel] = fields["normalized_sigma"][j]
        history["ood_score"][row, wheel] = fields["ood_score"][j]
        flagged[row, wheel] = bool(fields["out_of_distribution"][j])
        if has_bounds:
            history["peak_low"][row, wheel] = fields["peak_low"][j]
            history["peak_high"][row, wheel] = fields["peak_high"][j]
            contradicted[row, wheel] = bool(fields["contradicted"][j])
        status[row, wheel] = fields["status"][j]
    return EstimateHistory(
        step=ticks.astype(int),
        time=np.array([step_time[int(k)] for k in ticks]),
        stamp=history["stamp"],
        optimal_slip=history["optimal_slip"],
        sigma=history["sigma"],
        normalized_sigma=history["normalized_sigma"],
        status=status,
        ood_score=history["ood_score"],
        out_of_distribution=flagged,
        peak_low=history["peak_low"],
        peak_high=history["peak_high"],
        contradicted=contradicted,
    )


def result_from_bag(
    bag: str | Path | BagData, policy: str, scenario: str, seed: int, actuator: str = "", stop_speed: float = math.nan
) -> ClosedLoopResult:
    """The :class:`ClosedLoopResult` of a recorded graph run.

    Parameters
    ----------
    bag : str, Path or BagData
        The run's bag (or one already read).
    policy, scenario : str
        Set-point policy and scenario of the run (for labels).
    seed : int
        Seed of the run.
    actuator : str
        Label of the brake actuator of the run (for labels).
    stop_speed : float
        The simulator's stop speed, m/s (for labels).

    Raises
    ------
    ValueError
        The bag lacks a topic or a step that a report needs.
    """
    data = bag if isinstance(bag, BagData) else read_bag(bag, TOPICS)
    absent = [t for t in TOPICS if t not in data.topics]
    if absent:
        raise ValueError(f"bag {data.path} lacks topics {absent}")
    truth_fields = data["/ground_truth"]
    steps = np.unique(truth_fields["step"])
    truth = _by_step(truth_fields, steps)
    speed = _by_step(data["/ground_speed"], steps)
    wheels = _by_step(data["/wheel_states"], steps)
    commanded = data["/brake_command"]
    answered = np.isin(steps, commanded["step"])
    cmd = _by_step(commanded, steps[answered])
    reason, distance, stop_time = _end_of_roll(data["/sim_status"])

    def per_step(values: np.ndarray, fill) -> np.ndarray:
        out = np.full((len(steps), *values.shape[1:]), fill, dtype=values.dtype)
        out[answered] = values
        return out

    time = truth["header.stamp"]
    landing = LandingResult(
        scenario=scenario,
        seed=seed,
        dt=float(np.median(np.diff(time))) if len(time) > 1 else float("nan"),
        reason=reason,
        stopping_distance=distance,
        stopping_time=stop_time,
        step=steps.astype(int),
        time=time,
        position=truth["position"],
        speed=truth["speed"],
        wheel_rate=truth["angular_rate"],
        surface=truth["surface"],
        optimal_slip=truth["optimal_slip"],
        peak_friction=truth["peak_friction"],
        slip=truth["slip"],
        friction=truth["friction"],
        normal_load=truth["normal_load"],
        torque=truth["brake_torque"],
        measured_speed=speed["speed"],
        measured_wheel_rate=wheels["angular_rate"],
        measured_torque=wheels["brake_torque"],
        command=per_step(cmd["torque"], np.nan),
    )
    return ClosedLoopResult(
        landing=landing,
        policy=policy,
        estimates=_estimates(data["/friction_estimate"], dict(zip(steps.tolist(), time.tolist(), strict=True)))
        if data.topics["/friction_estimate"].count
        else None,
        setpoint=per_step(cmd["slip_setpoint"], np.nan),
        mode=per_step(cmd["mode"].astype(int), NO_MODE),
        limiting=per_step(cmd["torque"] < cmd["pilot_demand"][:, None] - 1e-9, False),
        pilot_demand=per_step(cmd["pilot_demand"], np.nan),
        measured_slip=np.full((len(steps), 2), np.nan),
        actuator=actuator,
        stop_speed=stop_speed,
    )
