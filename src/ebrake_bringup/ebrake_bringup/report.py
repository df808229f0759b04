"""Report of one closed-loop landing: metrics in JSON, a markdown summary and plots.

The same function reports a graph run (rebuilt from its bag) and an in-process run, so
their figures are computed by one piece of code.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # reports are files; no display is needed or assumed
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ebrake_bringup.closed_loop import ClosedLoopResult
from ebrake_bringup.metrics import MetricSettings, RunMetrics, compute_metrics, transition_metrics
from ebrake_controller.interfaces import MODE_FALLBACK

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
    "stop_speed": "m/s",
    "lock_count": "1",
    "longest_lock_at_speed": "s",
    "tire_safe": "",
    "reacquire_time_high_to_low": "s",
    "second_peak_high_to_low": "1",
    "friction_ratio_high_to_low": "1",
    "lock_count_high_to_low": "1",
}
METRIC_LABELS = {
    "stopping_distance": "distance to the stop speed",
    "stopping_time": "time to the stop speed",
    "locked_time": "locked time (wheel-seconds, both wheels)",
    "locked_time_high_to_low": "locked time after high-to-low changes (wheel-seconds)",
    "lock_count": "lock entries (both wheels)",
    "longest_lock_at_speed": "longest single lock above the tire speed",
    "tire_safe": "tire-safe (no lock > 300 ms above 10 m/s)",
}
"""Names that say what a metric is, where its key is shorter than the truth."""


LOCK_ACCOUNTING = (
    "every lock figure is per wheel: times are wheel-seconds summed over the two wheels (both wheels locked "
    "for 0.1 s count 0.2 s), counts are summed over the wheels; a wheel is locked while its true slip is above 0.9"
)
FIGSIZE = (10.0, 6.5)
"""One size for every report figure, inches."""
LOCK_COLOR, FALLBACK_COLOR = "tab:red", "0.6"


def _spans(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last + 1) rows of every run of True in ``mask``."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def _locked(result: ClosedLoopResult) -> np.ndarray:
    return result.landing.slip[:, WHEEL] > MetricSettings().lock_slip


def _shade(result: ClosedLoopResult, ax: Axes) -> list[Patch]:
    """Shade the lock and fallback periods of the wheel; the legend handles of what was shaded."""
    t = result.landing.time
    handles = []
    for mask, color, label in (
        (result.mode[:, WHEEL] == MODE_FALLBACK, FALLBACK_COLOR, "fallback set point (estimate unusable)"),
        (_locked(result), LOCK_COLOR, f"wheel locked (slip > {MetricSettings().lock_slip:g})"),
    ):
        spans = _spans(mask)
        for first, last in spans:
            ax.axvspan(t[first], t[min(last, len(t) - 1)], color=color, alpha=0.25, lw=0)
        if spans:
            handles.append(Patch(color=color, alpha=0.25, label=label))
    return handles


def _surfaces(result: ClosedLoopResult, ax: Axes, label: bool) -> None:
    """Dotted line at each surface change under the wheel; the surface names along the top if ``label``."""
    land = result.landing
    surface = land.surface[:, WHEEL]
    changes = [0, *(np.flatnonzero(surface[1:] != surface[:-1]) + 1)]
    for k in changes[1:]:
        ax.axvline(land.time[k], color="0.3", lw=0.8, ls=":")
    if label:
        ends = [*changes[1:], len(surface) - 1]
        for k, k_end in zip(changes, ends, strict=True):
            middle = 0.5 * (land.time[k] + land.time[k_end])
            ax.text(middle, 1.01, str(surface[k]), transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                    fontsize=9, color="0.2")  # fmt: skip


def _title(result: ClosedLoopResult, what: str) -> str:
    land = result.landing
    actuator = result.actuator or "actuator not recorded"
    return f"{land.scenario}: {what}. Policy {result.policy}, actuator {actuator}, seed {land.seed}, left wheel"


def _finish(fig: Figure, panels: list[tuple[Axes, list]], result: ClosedLoopResult, title: str, path: Path) -> None:
    """Surfaces, shading, grid and an outside legend on every panel; then write ``path`` and free the figure."""
    for i, (ax, extra) in enumerate(panels):
        shaded = _shade(result, ax)
        _surfaces(result, ax, label=i == 0)
        ax.grid(alpha=0.3)
        handles, _ = ax.get_legend_handles_labels()
        if handles or extra or shaded:
            ax.legend(handles=[*handles, *extra, *shaded], loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
                      frameon=False)  # fmt: skip
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _figure() -> tuple[Figure, tuple[Axes, Axes]]:
    fig, axes = plt.subplots(2, 1, figsize=FIGSIZE, sharex=True, layout="constrained")
    return fig, (axes[0], axes[1])


def plot_estimate(result: ClosedLoopResult, path: Path) -> None:
    """True and estimated lambda*, the set point in use, the tire's bounds and contradictions, and the normalized
    sigma (like the paper's Fig. 4a/4c)."""
    land = result.landing
    fig, (top, bottom) = _figure()
    top.plot(land.time, land.optimal_slip[:, WHEEL], "k", lw=1.2, label="true $\\lambda^*$")
    if result.estimates is not None:
        est = result.estimates
        top.plot(
            est.time,
            est.optimal_slip[:, WHEEL],
            ".",
            color="tab:blue",
            ms=2.5,
            zorder=3,
            label="estimate $\\hat\\lambda^*$",
        )
        bottom.plot(est.time, est.normalized_sigma[:, WHEEL], color="tab:purple", lw=1)
        # The tire's bounds on lambda* (docs/estimator.md, "Tire evidence"), only where they say something.
        low, high = est.peak_low[:, WHEEL], est.peak_high[:, WHEEL]
        told = (low > 0.0) | (high < 1.0)
        if told.any():
            top.fill_between(est.time, low, high, where=told, step="post", color="tab:olive",
                             alpha=0.18, lw=0, zorder=0, label="tire bounds on $\\lambda^*$")  # fmt: skip
        hit = est.contradicted[:, WHEEL]
        if hit.any():
            top.plot(est.time[hit], est.optimal_slip[hit, WHEEL], "x", color="tab:red", ms=3.5, zorder=4,
                     label="contradicted by the tire")  # fmt: skip
    # The set point is drawn wide and pale under the estimate's dots, so that neither hides the other.
    top.plot(land.time, result.setpoint[:, WHEEL], color="tab:green", lw=3.5, alpha=0.45, zorder=1,
             label="set point in use")  # fmt: skip
    top.set_ylim(0.0, _slip_top(result))
    top.set_ylabel("optimal slip (1)")
    bottom.set_ylabel("$\\sigma / \\hat\\lambda^*$ (1)")
    bottom.set_xlabel("time since touchdown (s)")
    _finish(fig, [(top, []), (bottom, [])], result, _title(result, "optimal slip and its uncertainty"), path)


def _slip_top(result: ClosedLoopResult) -> float:
    """Top of a slip axis: the regulated range (twice the largest lambda*, at least 0.3), not the lock's 1."""
    return max(0.3, 2.0 * float(np.nanmax(result.landing.optimal_slip[:, WHEEL])))


def plot_slip_friction(result: ClosedLoopResult, path: Path) -> None:
    """True slip against lambda* and the set point, and friction against its peak (like the paper's Fig. 4b/4d)."""
    land = result.landing
    fig, (top, bottom) = _figure()
    top_slip = _slip_top(result)
    top.plot(land.time, np.minimum(land.slip[:, WHEEL], top_slip), color="tab:blue", lw=1, label="slip $\\lambda$")
    top.plot(land.time, land.optimal_slip[:, WHEEL], "k--", lw=1, label="true $\\lambda^*$")
    top.plot(land.time, result.setpoint[:, WHEEL], color="tab:green", lw=1.2, alpha=0.8, label="set point in use")
    extra = []
    off_scale = land.slip[:, WHEEL] > top_slip
    if off_scale.any():
        top.plot(land.time[off_scale], np.full(off_scale.sum(), top_slip), "^", color=LOCK_COLOR, ms=4, clip_on=False)
        extra.append(
            Line2D([], [], marker="^", ls="", color=LOCK_COLOR, label=f"slip above {top_slip:.2f} (off scale)")
        )
    top.set_ylim(0.0, top_slip)
    top.set_ylabel("slip (1)")
    bottom.plot(land.time, land.friction[:, WHEEL], color="tab:orange", lw=1, label="friction $\\mu$")
    bottom.plot(land.time, land.peak_friction[:, WHEEL], "k--", lw=1, label="peak $\\mu^*$")
    bottom.set_ylabel("friction (1)")
    bottom.set_xlabel("time since touchdown (s)")
    _finish(fig, [(top, extra), (bottom, [])], result, _title(result, "slip and friction"), path)


def plot_speed_distance(result: ClosedLoopResult, path: Path) -> None:
    """Ground speed, wheel speed and distance rolled over time."""
    land = result.landing
    fig, (top, bottom) = _figure()
    top.plot(land.time, land.speed, "k", lw=1.2, label="ground speed")
    # r omega = v (1 - lambda) by the definition of slip, with the plant's true slip.
    top.plot(land.time, land.speed * (1.0 - land.slip[:, WHEEL]), lw=0.8, label="wheel speed r$\\omega$")
    top.set_ylabel("speed (m/s)")
    bottom.plot(land.time, land.position, "k", lw=1.2, label="distance rolled")
    bottom.set_ylabel("distance (m)")
    bottom.set_xlabel("time since touchdown (s)")
    _finish(fig, [(top, []), (bottom, [])], result, _title(result, "speed and distance"), path)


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
    if isinstance(value, bool):
        return "yes" if value else "no"
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.4g}"


def write_report(
    result: ClosedLoopResult,
    out_dir: str | Path,
    run_info: dict[str, object] | None = None,
    missing: Sequence[str] = (),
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
    missing : sequence of str
        A graph run: one line per topic on which the bag lacks messages the simulator published
        (``GraphRunResult.missing``); the report then says first that its figures cover only what
        was recorded.

    Returns
    -------
    RunMetrics
        The metrics written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    metrics = compute_metrics(result)
    info = dict(run_info or {})
    changes = transition_metrics(result)
    land = result.landing
    payload = {
        "scenario": land.scenario,
        "policy": result.policy,
        "actuator": result.actuator,
        "seed": land.seed,
        "end_reason": land.reason,
        "metrics": metrics.as_dict(),
        "units": METRIC_UNITS,
        "lock_accounting": LOCK_ACCOUNTING,
        "transitions": [asdict(t) for t in changes],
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
    if land.reason == "stopped":
        end = (f"the ground speed reached the stop speed {_fmt(result.stop_speed)} m/s after "
               f"{land.stopping_time:.2f} s and {land.stopping_distance:.2f} m; the roll below it is not simulated, "
               "so the distance is to that speed, not to a standstill")  # fmt: skip
    else:
        end = f"ended without reaching the stop speed ({land.reason})"
    lines = [
        f"# Landing report: {land.scenario}, policy `{result.policy}`, actuator `{result.actuator}`, seed {land.seed}",
        "",
        f"End of roll: {end}.",
        "",
    ]
    if missing:
        lines += [
            "**Incomplete recording**: the bag lacks messages the simulator published, so the figures below are"
            " computed from what it holds:",
            "",
            *(f"- {line}" for line in missing),
            "",
        ]
    lines += [
        f"Tire safety: **{'PASS' if metrics.tire_safe else 'FAIL'}** (longest lock above 10 m/s "
        f"{metrics.longest_lock_at_speed * 1e3:.0f} ms; limit 300 ms).",
        "",
        f"Lock accounting: {LOCK_ACCOUNTING}",
        "",
        "| metric | value | unit |",
        "|---|---|---|",
        *(
            f"| {METRIC_LABELS.get(k, k)} | {_fmt(v)} | {METRIC_UNITS.get(k, '')} |"
            for k, v in metrics.as_dict().items()
        ),
    ]
    if changes:
        lines += [
            "",
            "Surface changes (per wheel; re-acquired: slip within +-0.02 of the new lambda* for 100 ms):",
            "",
            "| wheel | time (s) | speed (m/s) | change | re-acquired after (s) | locked (s) | locks | "
            "first peak | second peak | friction used / available |",
            "|---|---|---|---|---|---|---|---|---|---|",
            *(f"| {('left', 'right')[t.wheel]} | {t.time:.2f} | {t.speed:.1f} | {t.old_surface} -> {t.new_surface} | "
              f"{_fmt(t.reacquire_time)} | {t.locked_time:.3f} | {t.lock_count} | {t.first_peak:.3f} | "
              f"{_fmt(t.second_peak)} | {t.friction_ratio:.3f} |" for t in changes),
        ]  # fmt: skip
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
