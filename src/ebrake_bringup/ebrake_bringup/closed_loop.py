"""A whole closed-loop landing in one process: simulator core, estimator core and controller, no ROS.

Per plant step k, in the order the ROS graph runs it (docs/architecture.md, lockstep):

1. the plant gives the measurement of step k (and the ground truth, for the record and
   the ``oracle`` policy);
2. the estimator takes it (reconstruction, window) and, if k % decimation == 0, forms
   the estimates of both wheels with ``step == k``;
3. the controller answers step k from that measurement and the estimates of this tick;
4. the plant applies the command and advances to k + 1.

The answer is therefore a function of (scenario, configs, seed): the sensor noise and
the MC-dropout masks are both seeded with ``seed``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ebrake_common.aircraft import AircraftParams, load_aircraft
from ebrake_controller.controller import Controller, ControllerConfig
from ebrake_controller.interfaces import WHEELS
from ebrake_controller.setpoint import ESTIMATE_POLICIES, ESTIMATOR_KIND
from ebrake_estimator.baseline import BaselinePredictor
from ebrake_estimator.pipeline import EstimatorPipeline
from ebrake_estimator.rls import RlsPredictor
from ebrake_sim.actuator_presets import actuator_label, actuator_preset, resolve_actuator
from ebrake_sim.landing import LandingRecorder, LandingResult
from ebrake_sim.plant import REASON_DIVERGED, LandingConfig, Plant
from ebrake_sim.runway import Scenario, load_scenario

NO_MODE = -1
"""Mode recorded for the final row, which no command answers."""


@dataclass(frozen=True)
class EstimateHistory:
    """The estimates of every estimator tick, both wheels: arrays of shape (M,) or (M, 2).

    Attributes
    ----------
    step : ndarray of int
        Tick step k.
    time : ndarray
        Sim time of the tick, s.
    stamp : ndarray
        Time of the newest pair in each wheel's window, s.
    optimal_slip, sigma, normalized_sigma : ndarray
        MC-dropout mean of lambda*, its sigma and sigma / mean, 1 (NaN when not formed).
    status : ndarray of int
        STATUS_* per wheel.
    ood_score : ndarray
        Out-of-distribution measure per wheel, 1 (0 when not formed; flagged when >= 1).
    out_of_distribution : ndarray of bool
        ``ood_score >= 1`` per wheel.
    peak_low, peak_high : ndarray
        The tire evidence's bounds on lambda* per wheel, 1 (0 and 1 when it says nothing).
    contradicted : ndarray of bool
        The estimate lies outside those bounds, per wheel.
    """

    step: np.ndarray
    time: np.ndarray
    stamp: np.ndarray
    optimal_slip: np.ndarray
    sigma: np.ndarray
    normalized_sigma: np.ndarray
    status: np.ndarray
    ood_score: np.ndarray
    out_of_distribution: np.ndarray
    peak_low: np.ndarray
    peak_high: np.ndarray
    contradicted: np.ndarray

    def __len__(self) -> int:
        return len(self.step)


@dataclass(frozen=True)
class ClosedLoopResult:
    """A closed-loop landing: the plant's record, the estimates, and what the controller decided.

    Per-step arrays have one row per step of ``landing`` (K + 1 rows); the final row, which
    no command answers, holds NaN / ``NO_MODE`` / False.

    Attributes
    ----------
    landing : LandingResult
        Plant time histories, stopping distance and time.
    policy : str
        Set-point policy of the run.
    estimates : EstimateHistory or None
        Estimator ticks; None when the run had no estimator (oracle / fixed without a model).
    setpoint : ndarray, (K + 1, 2)
        Slip set point in use, 1 (NaN where none: PILOT, RELEASED).
    mode : ndarray of int, (K + 1, 2)
        MODE_* per wheel.
    limiting : ndarray of bool, (K + 1, 2)
        Whether anti-skid reduced the pilot's demand.
    pilot_demand : ndarray, (K + 1,)
        Pilot's demand per wheel, N m.
    measured_slip : ndarray, (K + 1, 2)
        Slip the controller formed from the measurement, 1.
    actuator : str
        Label of the brake actuator: its preset name, or its values for one given by parameters.
    stop_speed : float
        Ground speed that ended the roll, m/s (NaN if unknown).
    """

    landing: LandingResult
    policy: str
    estimates: EstimateHistory | None
    setpoint: np.ndarray
    mode: np.ndarray
    limiting: np.ndarray
    pilot_demand: np.ndarray
    measured_slip: np.ndarray
    actuator: str = ""
    stop_speed: float = math.nan


def estimator_kind(estimator: EstimatorPipeline) -> str:
    """The kind (``ebrake_estimator.pipeline.KINDS``) of the estimator's predictor."""
    if isinstance(estimator.predictor, RlsPredictor):
        return "rls"
    if isinstance(estimator.predictor, BaselinePredictor):
        return "baseline"
    return "mlp"


def run_closed_loop(
    scenario: Scenario | str,
    controller_config: ControllerConfig,
    estimator: EstimatorPipeline | None = None,
    aircraft: AircraftParams | None = None,
    landing_config: LandingConfig | None = None,
    seed: int = 0,
    actuator: str | None = None,
) -> ClosedLoopResult:
    """Run one landing with the anti-skid controller in the loop.

    Parameters
    ----------
    scenario : Scenario or str
        Runway, or a scenario name / path.
    controller_config : ControllerConfig
        Gains, policy, pilot profile.
    estimator : EstimatorPipeline, optional
        Estimator core; required by the ``mlp`` and ``uncertainty_aware`` policies. It is
        reset (and its MC dropout reseeded with ``seed``) before the run.
    aircraft : AircraftParams, optional
        Plant and controller model; default ``config/p180.yaml`` of ebrake_common.
    landing_config : LandingConfig, optional
        Step rate, stop speed, actuator, sensors; default ``LandingConfig()`` with the actuator
        of the scenario file's ``actuator`` preset if it names one. A given config is used as is
        (its actuator too) unless ``actuator`` names a preset.
    seed : int
        Seed of the sensor noise and of the MC-dropout masks, >= 0.
    actuator : str, optional
        Brake actuator preset (``ebrake_sim.actuator_presets.ACTUATOR_PRESETS``); overrides the
        scenario's and the landing config's actuator.

    Returns
    -------
    ClosedLoopResult

    Raises
    ------
    ValueError
        A policy that needs the estimator without one, an unknown actuator preset (the message names
        the allowed ones), or bad scenario or parameters.
    """
    policy = controller_config.setpoint.policy
    if estimator is None and policy in ESTIMATE_POLICIES:
        raise ValueError(f"policy {policy!r} needs an estimator (EstimatorPipeline), got None")
    kind = estimator_kind(estimator) if estimator is not None else None
    if estimator is not None and policy in ESTIMATE_POLICIES and kind != ESTIMATOR_KIND[policy]:
        raise ValueError(f"policy {policy!r} needs an estimator of kind {ESTIMATOR_KIND[policy]!r}, got {kind!r}")
    scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    preset = actuator or (scenario.actuator if landing_config is None else None)
    aircraft = aircraft if aircraft is not None else load_aircraft()
    if landing_config is None:
        landing_config = LandingConfig(actuator=resolve_actuator(preset)) if preset else LandingConfig()
    elif preset:
        landing_config = replace(landing_config, actuator=actuator_preset(preset))
    label = preset or actuator_label(landing_config.actuator)
    plant = Plant(scenario, aircraft, landing_config)
    plant.reset(seed)
    controller = Controller(controller_config, aircraft, landing_config.actuator)
    if estimator is not None:
        estimator.reset(seed)
    oracle = policy == "oracle"

    recorder = LandingRecorder(plant)
    decided: list[tuple] = []
    ticks: list[tuple] = []
    while not plant.finished:
        m = plant.measure()
        recorder.before_step(m)
        estimates = estimator.update(m) if estimator is not None else []
        if estimates:
            left, right = estimates
            ticks.append((m.step, m.time, left.time, right.time, left.optimal_slip, right.optimal_slip,
                          left.sigma, right.sigma, left.normalized_sigma, right.normalized_sigma,
                          left.status, right.status, left.ood_score, right.ood_score,
                          left.out_of_distribution, right.out_of_distribution, left.peak_low, right.peak_low,
                          left.peak_high, right.peak_high, left.contradicted, right.contradicted))  # fmt: skip
        truth = plant.truth().optimal_slip if oracle else None
        out = controller.command(m, estimates, truth)
        decided.append((*out.slip_setpoint, *out.mode, *out.limiting, out.pilot_demand, *out.slip))
        plant.step(out.torque)
        recorder.after_step()
    # The recorder adds a row for the final state (no command answers it) unless the roll diverged.
    if plant.reason != REASON_DIVERGED:
        decided.append((math.nan, math.nan, NO_MODE, NO_MODE, False, False, math.nan, math.nan, math.nan))
    landing = recorder.result()
    table = np.array(decided, dtype=float)
    history = None
    if estimator is not None:
        t = np.array(ticks, dtype=float).reshape(-1, 22)
        history = EstimateHistory(
            step=t[:, 0].astype(int),
            time=t[:, 1],
            stamp=t[:, 2:4],
            optimal_slip=t[:, 4:6],
            sigma=t[:, 6:8],
            normalized_sigma=t[:, 8:10],
            status=t[:, 10:12].astype(int),
            ood_score=t[:, 12:14],
            out_of_distribution=t[:, 14:16].astype(bool),
            peak_low=t[:, 16:18],
            peak_high=t[:, 18:20],
            contradicted=t[:, 20:22].astype(bool),
        )
    return ClosedLoopResult(
        landing=landing,
        policy=policy,
        estimates=history,
        setpoint=table[:, 0:WHEELS],
        mode=table[:, 2:4].astype(int),
        limiting=table[:, 4:6].astype(bool),
        pilot_demand=table[:, 6],
        measured_slip=table[:, 7:9],
        actuator=label,
        stop_speed=landing_config.stop_speed,
    )
