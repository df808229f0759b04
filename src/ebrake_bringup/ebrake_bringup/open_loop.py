"""The open-loop roll of the paper's Fig. 3 (section IV-A): its settings, what its graph run produced, the
analysis of its bag and the report. ``scripts/open_loop.py`` runs it."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # reports are files; no display is needed or assumed
import matplotlib.pyplot as plt
import numpy as np

from ebrake_bringup.bag import BagData, read_bag
from ebrake_common.aircraft import AircraftParams, load_aircraft
from ebrake_common.friction import Burckhardt
from ebrake_estimator.metrics import LOW_SLIP, summarize
from ebrake_estimator.pipeline import EstimatorSettings
from ebrake_estimator.reconstruction import Rejection, reconstruct_batch
from ebrake_msgs.msg import FrictionEstimate, SimStatus
from ebrake_sim.runway import load_scenario
from ebrake_sim.sinusoid_brake import SinusoidBrake

READ_TOPICS = ("/ground_speed", "/wheel_states", "/ground_truth", "/friction_estimate", "/brake_command", "/sim_status")
FORMED = (FrictionEstimate.STATUS_OK, FrictionEstimate.STATUS_DEGRADED)
"""Statuses whose estimate carries a finite lambda*_hat and sigma (what the metrics score)."""
STATUS_NAMES = {
    FrictionEstimate.STATUS_WARMING_UP: "warming_up",
    FrictionEstimate.STATUS_OK: "ok",
    FrictionEstimate.STATUS_DEGRADED: "degraded",
    FrictionEstimate.STATUS_STALE: "stale",
    FrictionEstimate.STATUS_INVALID: "invalid",
}
PAIR_TOLERANCE = 1e-12
"""Largest difference between a published pair and its batch reconstruction from the bag (both forms are
bit-identical by design; anything larger means the bag lacks a measurement the estimator had)."""


@dataclass(frozen=True)
class OpenLoopConfig:
    """One open-loop run through the graph.

    Parameters
    ----------
    out_dir : Path
        Folder for the bag, the node logs, the figures and the report.
    seed : int
        Seed of the sensor noise and of the MC-dropout masks, >= 0.
    scenario : str
        Runway scenario with one surface under both wheels (the paper's experiment: ``Wet``), so
        that one friction curve and one lambda* hold for the whole roll.
    brake : SinusoidBrake
        The open-loop torque.
    touchdown_speed : float
        Initial ground speed, m/s; 0 takes the aircraft file's (50 m/s).
    max_time : float
        Sim time after which the roll ends if it has not stopped, s, > 0.
    estimator_params : dict
        Extra ROS parameters of the estimator node.
    timeout : float
        Wall-clock bound on the roll, s, > 0.
    startup_timeout : float
        Wall-clock bound on discovery of each connection and on the recorder's last write, s, > 0.
    """

    out_dir: Path
    seed: int = 0
    scenario: str = "Wet"
    brake: SinusoidBrake = field(default_factory=SinusoidBrake)
    touchdown_speed: float = 0.0
    max_time: float = 120.0
    estimator_params: dict[str, object] = field(default_factory=dict)
    timeout: float = 600.0
    startup_timeout: float = 30.0

    def __post_init__(self) -> None:
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ValueError(f"OpenLoopConfig.seed must be an integer >= 0, got {self.seed!r}")
        segments = load_scenario(self.scenario).segments
        if len(segments) != 1 or len(set(segments[0].surfaces)) != 1:
            raise ValueError(f"OpenLoopConfig.scenario must have one surface under both wheels, got {self.scenario!r}")
        if not self.touchdown_speed >= 0.0:
            raise ValueError(f"OpenLoopConfig.touchdown_speed must be >= 0 m/s, got {self.touchdown_speed!r}")
        for name in ("max_time", "timeout", "startup_timeout"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"OpenLoopConfig.{name} must be a finite number > 0 s, got {value!r}")

    def estimator_setting(self, name: str) -> object:
        """An estimator node parameter of the run: the override, else the node's default (EstimatorSettings)."""
        return self.estimator_params.get(name, getattr(EstimatorSettings(), name))


@dataclass(frozen=True)
class OpenLoopRun:
    """What the graph run produced.

    Attributes
    ----------
    bag : Path
        The rosbag2 folder.
    final_status : SimStatus
        The simulator's last status (ABORTED with reason max_time when the roll was cut short).
    roll_wall_time : float
        Wall seconds from the first simulated step to the end of the roll, s.
    answered : int
        Steps this script's brake answered.
    """

    bag: Path
    final_status: SimStatus
    roll_wall_time: float
    answered: int


# --------------------------------------------------------------------------------------------
# Analysis of the bag


@dataclass(frozen=True)
class WheelEstimates:
    """One wheel's estimator ticks from the bag, with the window each estimate was formed on.

    Attributes
    ----------
    time : np.ndarray
        Sim time of the tick, s.
    optimal_slip, sigma, normalized_sigma : np.ndarray
        lambda*_hat, its sigma and sigma / lambda*_hat, 1 (NaN when not formed).
    status : np.ndarray
        FrictionEstimate.STATUS_* per tick.
    slip, friction : np.ndarray
        The latest reconstructed pair the message carries, 1 (NaN while the window is empty).
    window_slip : np.ndarray
        Mean slip of the window's 15 pairs, from the batch reconstruction of the recorded
        measurements, 1 (NaN where the window is not full).
    truth : np.ndarray
        True lambda* under the wheel at the tick, 1.
    """

    time: np.ndarray
    optimal_slip: np.ndarray
    sigma: np.ndarray
    normalized_sigma: np.ndarray
    status: np.ndarray
    slip: np.ndarray
    friction: np.ndarray
    window_slip: np.ndarray
    truth: np.ndarray

    @property
    def formed(self) -> np.ndarray:
        """Ticks with an estimate (OK or DEGRADED)."""
        return np.isin(self.status, FORMED)


def _by_step(fields: dict[str, np.ndarray], name: str) -> dict[str, np.ndarray]:
    """Rows of a per-step topic sorted by step; every step 0..K exactly once, as lockstep publishes it."""
    steps = fields["step"].astype(np.int64)
    order = np.argsort(steps, kind="stable")
    if not np.array_equal(steps[order], np.arange(len(steps))):
        raise ValueError(f"{name}: the bag does not hold every step exactly once")
    return {key: values[order] for key, values in fields.items()}


def wheel_estimates(data: BagData, aircraft: AircraftParams, window: int) -> tuple[list[WheelEstimates], dict]:
    """Both wheels' ticks from a bag, each with its window slip; and the reconstruction's rejection counts.

    The estimator's pairs are rebuilt with :func:`reconstruct_batch` (the default
    ``ReconstructionConfig``, as the node runs it) from the recorded measurements; the
    window of the tick at step k is the latest ``window`` valid pairs at steps <= k, as in
    ``SlipWindow``. Each formed estimate's newest pair must equal the pair its message
    carries, which proves that the bag holds what the estimator saw.

    Raises
    ------
    ValueError
        A step missing from a per-step topic, or a published pair the reconstruction does not reproduce.
    """
    speed = _by_step(data["/ground_speed"], "/ground_speed")
    wheels = _by_step(data["/wheel_states"], "/wheel_states")
    truth = _by_step(data["/ground_truth"], "/ground_truth")
    t = wheels["header.stamp"]
    batch = reconstruct_batch(t, speed["speed"], wheels["angular_rate"], wheels["brake_torque"], aircraft)
    est = data["/friction_estimate"]
    out = []
    rejected: dict[str, dict[str, float]] = {}
    for wheel in (0, 1):
        rows = np.flatnonzero(est["wheel"] == wheel)
        rows = rows[np.argsort(est["step"][rows], kind="stable")]
        ticks = est["step"][rows].astype(np.int64)
        valid = np.flatnonzero(batch.valid[:, wheel])
        held = np.searchsorted(valid, ticks, side="right")  # valid pairs at steps <= tick
        window_slip = np.full(len(ticks), np.nan)
        newest = np.full((len(ticks), 2), np.nan)
        for j, n in enumerate(held):
            if n >= window:
                window_slip[j] = batch.slip[valid[n - window : n], wheel].mean()
            if n:
                newest[j] = batch.slip[valid[n - 1], wheel], batch.mu[valid[n - 1], wheel]
        status = est["status"][rows].astype(int)
        formed = np.isin(status, FORMED)
        published = np.column_stack([est["slip"][rows], est["friction"][rows]])
        gap = np.abs(published[formed] - newest[formed])
        if gap.size and not np.nanmax(gap) <= PAIR_TOLERANCE:
            raise ValueError(f"wheel {wheel}: published pairs differ from the reconstruction by {np.nanmax(gap):.3g}")
        out.append(
            WheelEstimates(
                time=t[ticks],
                optimal_slip=est["optimal_slip"][rows],
                sigma=est["sigma"][rows],
                normalized_sigma=est["normalized_sigma"][rows],
                status=status,
                slip=published[:, 0],
                friction=published[:, 1],
                window_slip=window_slip,
                truth=truth["optimal_slip"][ticks, wheel],
            )
        )
        reasons = batch.reason[:, wheel]
        rejected[f"wheel_{wheel}"] = {
            "accepted_fraction": float(np.mean(reasons == 0)),
            **{f"{r.name.lower()}_fraction": float(np.mean(reasons == r.value)) for r in Rejection},
        }
    return out, rejected


def wheel_metrics(w: WheelEstimates) -> dict[str, object]:
    """Accuracy and uncertainty of one wheel's formed estimates, overall and by window slip (< / >= LOW_SLIP)."""
    f = w.formed
    out: dict[str, object] = {
        "status_counts": {name: int(np.sum(w.status == s)) for s, name in STATUS_NAMES.items()},
        **summarize(w.optimal_slip[f], w.truth[f], w.window_slip[f], w.sigma[f]),
    }
    low = f & (w.window_slip < LOW_SLIP)
    high = f & (w.window_slip >= LOW_SLIP)
    nu_low = float(np.mean(w.normalized_sigma[low])) if low.any() else math.nan
    nu_high = float(np.mean(w.normalized_sigma[high])) if high.any() else math.nan
    out["normalized_sigma"] = {"mean_low_slip": nu_low, "mean_high_slip": nu_high, "ratio_low_high": nu_low / nu_high}
    return out


def plant_summary(data: BagData) -> dict[str, float]:
    """How much of the slip range the roll explored (true slip of the left wheel, fraction of steps)."""
    slip = _by_step(data["/ground_truth"], "/ground_truth")["slip"][:, 0]
    bands = {"below_0.02": slip < 0.02, "0.02_to_0.08": (slip >= 0.02) & (slip < LOW_SLIP)}
    bands |= {"0.08_to_0.3": (slip >= LOW_SLIP) & (slip < 0.3), "0.3_to_0.99": (slip >= 0.3) & (slip < 0.99)}
    bands["locked_0.99_up"] = slip >= 0.99
    return {
        "slip_min": float(slip.min()),
        "slip_max": float(slip.max()),
        **{f"time_fraction_{name}": float(np.mean(mask)) for name, mask in bands.items()},
    }


def design_figures(brake: SinusoidBrake, aircraft: AircraftParams, curve: Burckhardt, speeds: tuple[float, float]):
    """The sinusoid's landmarks on the model: per-wheel torques at touchdown and at the stop speed, N m."""
    r = aircraft.wheel_radius
    low, high = brake.bias - brake.amplitude, brake.bias + brake.amplitude
    grid = np.linspace(0.0, curve.optimal_slip, 20001)

    def slip_at(torque: float, speed: float) -> float:
        mu = torque / (r * aircraft.normal_load(speed))
        return float(grid[np.searchsorted(np.asarray(curve.mu(grid)), mu)]) if mu < curve.peak_friction else math.nan

    rows = {}
    for label, v in zip(("touchdown", "stop"), speeds, strict=True):
        load = aircraft.normal_load(v)
        rows[label] = {
            "speed_m_s": v,
            "peak_torque_n_m": r * curve.peak_friction * load,
            "spin_up_torque_n_m": r * float(curve.mu(1.0)) * load,
            "slip_at_min_torque": slip_at(low, v),
        }
    rate = 2 * math.pi * brake.frequency * brake.amplitude
    return {"min_torque_n_m": low, "max_torque_n_m": high, "peak_rate_n_m_s": rate, **rows}


def plot_fig3a(
    w: WheelEstimates, truth_time: np.ndarray, truth_slip: np.ndarray, surface: str, curve: Burckhardt, path: Path
) -> None:
    """(lambda, mu) pairs over the true curve, coloured by normalized sigma; slip over time."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 8), height_ratios=(3, 2))
    grid = np.linspace(0.0, 1.0, 1001)
    top.plot(grid, curve.mu(grid), color="k", lw=1.2, label=f"true {surface} curve")
    top.axvline(curve.optimal_slip, color="k", ls=":", lw=0.8, label=f"lambda* = {curve.optimal_slip:.3f}")
    f = w.formed
    dots = top.scatter(w.slip[f], w.friction[f], c=w.normalized_sigma[f], s=8, cmap="viridis", zorder=3)
    fig.colorbar(dots, ax=top, label="normalized sigma  sigma / lambda*_hat")
    top.set_xlabel("slip lambda")
    top.set_ylabel("friction mu")
    top.set_title("(a) reconstructed pairs at the estimator ticks (left wheel)")
    top.legend(loc="lower right")
    bottom.plot(truth_time, truth_slip, color="0.6", lw=0.8, label="true slip")
    bottom.plot(w.time[f], w.slip[f], ".", ms=2.5, color="C0", label="reconstructed slip (formed estimates)")
    bottom.axhline(LOW_SLIP, color="C3", ls="--", lw=0.8, label=f"slip {LOW_SLIP}")
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel("slip lambda")
    bottom.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_fig3b(w: WheelEstimates, threshold: float, path: Path) -> None:
    """lambda*_hat (+-2 sigma) against lambda* over time; normalized sigma over time."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    f = w.formed
    low = f & (w.window_slip < LOW_SLIP)
    high = f & (w.window_slip >= LOW_SLIP)
    top.plot(w.time, w.truth, color="k", lw=1.2, label="true lambda*")
    top.errorbar(w.time[f], w.optimal_slip[f], yerr=2 * w.sigma[f], fmt="none", ecolor="0.8", lw=0.6)
    top.plot(w.time[low], w.optimal_slip[low], ".", ms=3, color="C1", label=f"lambda*_hat, window slip < {LOW_SLIP}")
    top.plot(w.time[high], w.optimal_slip[high], ".", ms=3, color="C0", label=f"lambda*_hat, window slip >= {LOW_SLIP}")
    top.set_ylabel("optimal slip")
    top.set_title("(b) estimate +-2 sigma and normalized uncertainty (left wheel)")
    top.legend(loc="upper right", fontsize=8)
    bottom.plot(w.time[low], w.normalized_sigma[low], ".", ms=3, color="C1")
    bottom.plot(w.time[high], w.normalized_sigma[high], ".", ms=3, color="C0")
    bottom.axhline(threshold, color="C3", ls="--", lw=0.8, label=f"DEGRADED above {threshold:g}")
    bottom.set_yscale("log")
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel("sigma / lambda*_hat")
    bottom.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def analyse(run: OpenLoopRun, config: OpenLoopConfig) -> dict[str, object]:
    """Read the bag, score the estimates, write the figures; returns the metrics (without wall times)."""
    data = read_bag(run.bag, READ_TOPICS)
    aircraft = load_aircraft()
    window = config.estimator_setting("window")
    wheels, rejected = wheel_estimates(data, aircraft, window)
    surface, curve = load_scenario(config.scenario).surface_at(0.0, 0)
    truth = _by_step(data["/ground_truth"], "/ground_truth")
    out = Path(config.out_dir)
    plot_fig3a(wheels[0], truth["header.stamp"], truth["slip"][:, 0], surface, curve, out / "fig3a_slip_friction.png")
    threshold = float(config.estimator_setting("degraded_threshold"))
    plot_fig3b(wheels[0], threshold, out / "fig3b_estimate.png")
    touchdown = config.touchdown_speed or aircraft.touchdown_speed
    status = run.final_status
    return {
        "config": {
            "scenario": config.scenario,
            "seed": config.seed,
            "brake": asdict(config.brake),
            "touchdown_speed_m_s": touchdown,
            "max_time_s": config.max_time,
            "estimator_decimation": config.estimator_setting("decimation"),
            "estimator_params": config.estimator_params,
        },
        "design": design_figures(config.brake, aircraft, curve, (touchdown, 5.0)),
        "run": {
            "steps": int(status.step),
            "sim_time_s": float(status.elapsed),
            "reason": status.reason,
            "missed_steps": int(status.missed_steps),
            "rejected_commands": int(status.rejected_commands),
            "answered_steps": run.answered,
            "roll_wall_time_s": round(run.roll_wall_time, 3),
            "real_time_factor": round(float(status.elapsed) / run.roll_wall_time, 3),
        },
        "plant": plant_summary(data),
        "reconstruction_rejections": rejected,
        "true_optimal_slip": float(curve.optimal_slip),
        "wheels": {f"wheel_{i}": wheel_metrics(w) for i, w in enumerate(wheels)},
    }


def _fmt(value: object) -> str:
    return f"{value:.4f}" if isinstance(value, float) else str(value)


def write_report(metrics: dict, out: Path, command: str) -> None:
    """``report.md``: what was run, the sinusoid's design figures, the accuracy table and the paper's claims."""
    run, design, plant = metrics["run"], metrics["design"], metrics["plant"]
    brake = metrics["config"]["brake"]
    lines = [
        "# Open-loop experiment (paper section IV-A, Fig. 3)",
        "",
        f"Command: `{command}`",
        "",
        f"Scenario {metrics['config']['scenario']} (true lambda* = {metrics['true_optimal_slip']:.4f}), seed"
        f" {metrics['config']['seed']}, touchdown {metrics['config']['touchdown_speed_m_s']:g} m/s; brake torque"
        f" per wheel T = clip({brake['bias']:g} + {brake['amplitude']:g} sin(2 pi {brake['frequency']:g} t), 0,"
        f" {brake['max_torque']:g}) N m. Simulator and estimator nodes in lockstep; this script is the brake.",
        "",
        f"Roll: {run['steps']} steps, {run['sim_time_s']:.2f} s sim ({run['reason']}), {run['roll_wall_time_s']:.1f} s"
        f" wall (x{run['real_time_factor']:.2f} real time), missed {run['missed_steps']}, rejected commands"
        f" {run['rejected_commands']}.",
        "",
        "## Sinusoid against the model",
        "",
        "| at | speed [m/s] | peak friction torque r mu* F_z [N m] | spin-up torque r mu(1) F_z [N m]"
        " | slip at the minimum torque |",
        "|---|---|---|---|---|",
    ]
    for label in ("touchdown", "stop"):
        row = design[label]
        lines.append(
            f"| {label} | {row['speed_m_s']:g} | {row['peak_torque_n_m']:.0f} | {row['spin_up_torque_n_m']:.0f}"
            f" | {row['slip_at_min_torque']:.4f} |"
        )
    lines += [
        "",
        f"Torque range {design['min_torque_n_m']:g} to {design['max_torque_n_m']:g} N m, peak rate"
        f" {design['peak_rate_n_m_s']:.0f} N m/s. True slip of the left wheel: {plant['slip_min']:.4f} to"
        f" {plant['slip_max']:.4f}; fraction of steps "
        + ", ".join(f"{k.removeprefix('time_fraction_')} {v:.3f}" for k, v in plant.items() if k.startswith("time_")),
        "",
        "## Estimates (formed = OK or DEGRADED; window slip = mean slip of the 15 pairs)",
        "",
        "| wheel | statuses | RMSE all | RMSE slip < 0.08 (n) | RMSE slip >= 0.08 (n) | 95 % coverage < / >="
        " | mean sigma/lambda*_hat < / >= | ratio |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, w in metrics["wheels"].items():
        counts = ", ".join(f"{k} {v}" for k, v in w["status_counts"].items() if v)
        nu = w["normalized_sigma"]
        lo, hi = w["low_slip"], w["high_slip"]
        lines.append(
            f"| {name} | {counts} | {_fmt(w['all']['rmse'])} | {_fmt(lo['rmse'])} ({lo['n']:.0f}) |"
            f" {_fmt(hi['rmse'])} ({hi['n']:.0f}) | {_fmt(lo.get('coverage'))} / {_fmt(hi.get('coverage'))} |"
            f" {_fmt(nu['mean_low_slip'])} / {_fmt(nu['mean_high_slip'])} | {_fmt(nu['ratio_low_high'])} |"
        )
    left = metrics["wheels"]["wheel_0"]
    larger_error = left["low_slip"]["rmse"] > left["high_slip"]["rmse"]
    larger_sigma = left["normalized_sigma"]["ratio_low_high"] > 1.0
    lines += [
        "",
        "Paper's claims (left wheel):",
        "",
        f"- uncertainty larger at low slip: {'holds' if larger_sigma else 'does not hold'} (mean normalized sigma"
        f" {_fmt(left['normalized_sigma']['mean_low_slip'])} at < 0.08 vs"
        f" {_fmt(left['normalized_sigma']['mean_high_slip'])} at >= 0.08);",
        f"- estimates more accurate at larger slip: {'holds' if larger_error else 'does not hold'} (RMSE"
        f" {_fmt(left['low_slip']['rmse'])} vs {_fmt(left['high_slip']['rmse'])}).",
        "",
        "Figures: `fig3a_slip_friction.png` (pairs over the true curve, slip over time),"
        " `fig3b_estimate.png` (estimate and normalized sigma over time). Numbers: `metrics.json`.",
        "",
    ]
    (out / "report.md").write_text("\n".join(lines))
