"""Report of one closed-loop landing: metrics in JSON, a markdown summary and plots.

The same function reports a graph run (rebuilt from its bag) and an in-process run, so
their figures are computed by one piece of code.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # reports are files; no display is needed or assumed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ebrake_controller.closed_loop import ClosedLoopResult  # noqa: E402
from ebrake_controller.metrics import RunMetrics, compute_metrics  # noqa: E402

WHEEL = 0
"""The paper reports the left wheel (symmetric operation); so do the plots."""

METRIC_UNITS = {
    "stopping_distance": "m",
    "stopping_time": "s",
    "braking_efficiency": "1",
    "setpoint_rmse": "1",
    "estimate_rmse": "1",
    "detection_time": "s",
    "peak_slip": "1",
    "locked_time": "s",
    "peak_overshoot_high_to_low": "1",
    "overshoot_area_high_to_low": "s",
    "locked_time_high_to_low": "s",
    "fallback_fraction": "1",
}


def _surface_changes(result: ClosedLoopResult, ax: Axes) -> None:
    land = result.landing
    surface = land.surface[:, WHEEL]
    for k in np.flatnonzero(surface[1:] != surface[:-1]) + 1:
        ax.axvline(land.time[k], color="0.5", lw=0.8, ls=":")


def _finish(fig: Figure, axes: tuple[Axes, ...], result: ClosedLoopResult, path: Path) -> None:
    """Surface changes and grid on every panel, then write ``path`` and free the figure."""
    for ax in axes:
        _surface_changes(result, ax)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_estimate(result: ClosedLoopResult, path: Path) -> None:
    """True and estimated lambda* with normalized sigma (like the paper's Fig. 4a/4c)."""
    land = result.landing
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    top.plot(land.time, land.optimal_slip[:, WHEEL], "k", lw=1.5, label="true $\\lambda^*$")
    top.plot(land.time, result.setpoint[:, WHEEL], color="tab:green", lw=1, alpha=0.8, label="set point in use")
    if result.estimates is not None:
        est = result.estimates
        top.plot(est.time, est.optimal_slip[:, WHEEL], color="tab:blue", lw=1, label="MLP $\\hat\\lambda^*$")
        bottom.plot(est.time, est.normalized_sigma[:, WHEEL], color="tab:red", lw=1)
    top.set_ylabel("optimal slip (1)")
    top.legend(loc="upper right", fontsize=8)
    top.set_title(f"{land.scenario}: optimal slip, policy {result.policy}")
    bottom.set_ylabel("$\\sigma / \\hat\\lambda^*$ (1)")
    bottom.set_xlabel("time since touchdown (s)")
    _finish(fig, (top, bottom), result, path)


def plot_slip_friction(result: ClosedLoopResult, path: Path) -> None:
    """True slip and friction over time (like the paper's Fig. 4b/4d)."""
    land = result.landing
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    top.plot(land.time, land.slip[:, WHEEL], color="tab:blue", lw=1, label="slip $\\lambda$")
    top.plot(land.time, land.optimal_slip[:, WHEEL], "k--", lw=1, label="true $\\lambda^*$")
    top.set_ylim(0, max(0.3, float(np.nanpercentile(land.slip[:, WHEEL], 99.5)) * 1.1))
    top.set_ylabel("slip (1)")
    top.legend(loc="upper right", fontsize=8)
    bottom.plot(land.time, land.friction[:, WHEEL], color="tab:orange", lw=1, label="friction $\\mu$")
    bottom.plot(land.time, land.peak_friction[:, WHEEL], "k--", lw=1, label="peak $\\mu^*$")
    bottom.set_ylabel("friction (1)")
    bottom.set_xlabel("time since touchdown (s)")
    bottom.legend(loc="upper right", fontsize=8)
    _finish(fig, (top, bottom), result, path)


def plot_speed_distance(result: ClosedLoopResult, path: Path) -> None:
    """Ground speed, wheel speeds and distance rolled over time."""
    land = result.landing
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    top.plot(land.time, land.speed, "k", lw=1.2, label="ground speed")
    # r omega = v (1 - lambda) by the definition of slip, with the plant's true slip.
    top.plot(land.time, land.speed * (1.0 - land.slip[:, WHEEL]), lw=0.8, label="wheel speed r$\\omega$ (left)")
    top.set_ylabel("speed (m/s)")
    top.legend(loc="upper right", fontsize=8)
    bottom.plot(land.time, land.position, "k", lw=1.2)
    bottom.set_ylabel("distance (m)")
    bottom.set_xlabel("time since touchdown (s)")
    _finish(fig, (top, bottom), result, path)


def strict_json(value: object) -> object:
    """JSON-ready copy: NaN becomes null, +-inf the strings "inf" / "-inf" (strict JSON has neither)."""
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    if isinstance(value, float | np.floating):
        value = float(value)
        if not math.isfinite(value):
            return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def _fmt(value: float) -> str:
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.4g}"


def write_report(
    result: ClosedLoopResult, out_dir: str | Path, run_info: dict[str, object] | None = None
) -> RunMetrics:
    """Write ``metrics.json``, ``report.md`` and the PNG plots of one run into ``out_dir``.

    Parameters
    ----------
    result : ClosedLoopResult
        The run (graph or in-process).
    out_dir : str or Path
        Folder for the files (created).
    run_info : dict, optional
        Extra figures of the run (wall time, real-time factor, missed steps, ...), written as is.

    Returns
    -------
    RunMetrics
        The metrics written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    metrics = compute_metrics(result)
    info = dict(run_info or {})
    payload = {
        "scenario": result.landing.scenario,
        "policy": result.policy,
        "seed": result.landing.seed,
        "end_reason": result.landing.reason,
        "metrics": metrics.as_dict(),
        "units": METRIC_UNITS,
        "run": info,
    }
    (out / "metrics.json").write_text(json.dumps(strict_json(payload), indent=2, allow_nan=False) + "\n")
    plots = {
        "estimate.png": plot_estimate,
        "slip_friction.png": plot_slip_friction,
        "speed_distance.png": plot_speed_distance,
    }
    for name, plot in plots.items():
        plot(result, out / name)
    lines = [
        f"# Landing report: {result.landing.scenario}, policy `{result.policy}`, seed {result.landing.seed}",
        "",
        f"End of roll: {result.landing.reason}.",
        "",
        "| metric | value | unit |",
        "|---|---|---|",
        *(f"| {k} | {_fmt(v)} | {METRIC_UNITS.get(k, '')} |" for k, v in metrics.as_dict().items()),
    ]
    if info:
        lines += [
            "",
            "| run | value |",
            "|---|---|",
            *(f"| {k} | {_fmt(v) if isinstance(v, float) else v} |" for k, v in info.items()),
        ]
    lines += ["", *(f"![{name}]({name})" for name in plots), ""]
    (out / "report.md").write_text("\n".join(lines))
    return metrics
