#!/usr/bin/env python3
"""Closed-loop campaign: the 15 scenarios of Table I under every set-point policy, in-process.

    .venv/bin/python scripts/campaign.py --out out/campaign            # all policies, seed 0
    .venv/bin/python scripts/campaign.py --seeds 0 1 2 --workers 2     # more noise seeds
    .venv/bin/python scripts/campaign.py --scenarios off_family --out out/campaign_off   # off-family runways
    .venv/bin/python scripts/campaign.py --scenarios table_i off_family my_runway.yaml  # both, and a file

Policies: ``mlp`` (the paper), ``oracle`` (true lambda*, evaluation only),
``uncertainty_aware``, and ``fixed`` at each ``--fixed`` set point (to find the best
fixed one). Every run of one scenario and seed shares the sensor-noise and
MC-dropout seed, so policies differ only by what they decide. Without the trained
model (``src/ebrake_estimator/models/slip_estimator.npz``, the nodes' default, or ``--model``) the estimate
policies are skipped and the summary says so.

``--actuator slow medium fast`` repeats the campaign for each brake actuator preset
(ebrake_sim.actuator_presets; default ``slow``, the aircraft file's).

Writes to ``--out``: ``results.json`` (every run's metrics and the settings),
``summary.md`` (tables and the targets checked, one section per actuator), and per
actuator ``<actuator>/traces/*.png`` (slip, set point and estimate per scenario) and
``<actuator>/stopping_distance.png``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import multiprocessing
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

# One BLAS thread per process (docs/estimator.md): the machine is shared and the workers are the parallelism.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parent.parent

import numpy as np  # noqa: E402

from ebrake_bringup.closed_loop import run_closed_loop  # noqa: E402
from ebrake_bringup.metrics import MetricSettings, compute_metrics, transition_metrics, transitions  # noqa: E402
from ebrake_bringup.report import strict_json  # noqa: E402
from ebrake_common.aircraft import load_aircraft  # noqa: E402
from ebrake_controller.interfaces import STATUS_DEGRADED, STATUS_OK  # noqa: E402
from ebrake_controller.parameters import load_controller_config  # noqa: E402
from ebrake_controller.setpoint import ESTIMATE_POLICIES, ESTIMATOR_KIND, POLICIES  # noqa: E402
from ebrake_estimator.artifact_error import ArtifactError  # noqa: E402
from ebrake_estimator.estimator_artifact import DEFAULT_ESTIMATOR  # noqa: E402
from ebrake_estimator.pipeline import EstimatorPipeline, EstimatorSettings, load_predictor, make_predictor  # noqa: E402
from ebrake_sim.actuator_presets import ACTUATOR_PRESETS, check_preset_name  # noqa: E402
from ebrake_sim.runway import OFF_FAMILY, load_scenario  # noqa: E402

TABLE_I = ("Snow", "Wet", "Dry", "SDS", "WSW", "DSD", "SWS", "WDW", "DWD", "SWD", "WDS", "DSW", "DW", "WD", "SD")
"""Table I of Crocetti et al. 2021, in the table's order."""
OTHER_FIGURES = ("braking_efficiency", "setpoint_rmse", "estimate_rmse", "detection_time", "peak_slip",
                 "locked_time", "fallback_fraction")  # fmt: skip
STEADY_AFTER = 1.0
"""Time after touchdown from which a fixed-road run counts as steady braking, s."""
TRACE_STRIDE = 5
"""Rows kept per trace point in the plots (5 ms at 1 kHz)."""

_pipelines: dict[str, EstimatorPipeline] = {}
"""The estimators of this worker by kind: ``mlp`` (when the model loads) and ``rls``."""


def _init_worker(model: str | None, settings: EstimatorSettings) -> None:
    """Per worker process: one thread, and the estimators loaded once."""
    import torch

    torch.set_num_threads(1)
    _pipelines.clear()
    if model is not None:
        _pipelines["mlp"] = EstimatorPipeline(load_predictor(model, settings.samples, settings.window),
                                              load_aircraft(), settings)  # fmt: skip
    _pipelines["rls"] = EstimatorPipeline(make_predictor("rls", samples=settings.samples, window=settings.window),
                                          load_aircraft(), settings)  # fmt: skip


def _run(task: tuple[str, str, float | None, int, str]) -> dict:
    """One landing; metrics plus a decimated trace of the left wheel."""
    scenario, policy, fixed, seed, actuator = task
    overrides = {"policy": policy} if fixed is None else {"policy": policy, "fixed_setpoint": fixed}
    config = load_controller_config(**overrides)
    start = time.perf_counter()
    pipeline = _pipelines.get(ESTIMATOR_KIND.get(policy, "mlp"))
    result = run_closed_loop(scenario, config, pipeline, seed=seed, actuator=actuator)
    wall = time.perf_counter() - start
    metrics = compute_metrics(result, MetricSettings())
    land = result.landing
    rows = slice(None, None, TRACE_STRIDE)
    trace = {
        "time": land.time[rows].tolist(),
        "slip": land.slip[rows, 0].tolist(),
        "optimal_slip": land.optimal_slip[rows, 0].tolist(),
        "setpoint": result.setpoint[rows, 0].tolist(),
    }
    nu_steady = math.nan
    if result.estimates is not None:
        est = result.estimates
        steady = (est.time >= STEADY_AFTER)[:, None] & np.isin(est.status, (STATUS_OK, STATUS_DEGRADED))
        nu_steady = float(np.median(est.normalized_sigma[steady])) if steady.any() else math.nan
        trace["estimate_time"] = est.time.tolist()
        trace["estimate"] = est.optimal_slip[:, 0].tolist()
        trace["normalized_sigma"] = est.normalized_sigma[:, 0].tolist()
    changes = [
        {"row": c.row, **asdict(t)} for c, t in zip(transitions(result), transition_metrics(result), strict=True)
    ]
    return {
        "scenario": scenario,
        "policy": policy if fixed is None else f"fixed@{fixed:.2f}",
        "seed": seed,
        "actuator": actuator,
        "metrics": {**metrics.as_dict(), "normalized_sigma_steady": nu_steady},
        "transitions": changes,
        "reason": land.reason,
        "steps": len(land),
        "wall_s": wall,
        "trace": trace,
    }


def _finite(x: float) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else ("∞" if x == math.inf else f"{x:.3f}")


def summarize(
    runs: list[dict],
    scenarios: list[str],
    policies: list[str],
    fixed_names: list[str],
    seeds: list[int],
    notes: list[str],
) -> str:
    """Markdown summary: stopping distances, targets, overshoot and estimator figures."""

    def mean_metric(scenario: str, policy: str, key: str) -> float:
        values = [r["metrics"][key] for r in runs if r["scenario"] == scenario and r["policy"] == policy]
        values = [v for v in values if v is not None]
        return float(np.mean(values)) if values else math.nan

    columns = [p for p in policies if p != "fixed"] + fixed_names
    lines = ["# Closed-loop campaign", "", f"Seeds {seeds}; stopping distance in m (mean over seeds).", ""]
    lines += [f"- {n}" for n in notes]
    lines += ["", "| scenario | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    totals = dict.fromkeys(columns, 0.0)
    for scenario in scenarios:
        row = []
        for col in columns:
            x = mean_metric(scenario, col, "stopping_distance")
            totals[col] += x
            row.append(f"{x:.2f}")
        lines.append(f"| {scenario} | " + " | ".join(row) + " |")
    lines.append("| **total** | " + " | ".join(f"**{totals[c]:.1f}**" for c in columns) + " |")
    best_fixed = min(fixed_names, key=lambda c: totals[c]) if fixed_names else None
    lines += ["", "## Targets", ""]
    if best_fixed and "oracle" in columns:
        lines.append(f"- best fixed set point: {best_fixed}, total {totals[best_fixed]:.1f} m "
                     f"({100 * (totals[best_fixed] / totals['oracle'] - 1):+.2f} % against oracle)")  # fmt: skip
    if "mlp" not in columns:
        lines.append("- mlp not run: its targets are not evaluated")
    if "mlp" in columns and "oracle" in columns:
        worst = max(
            (mean_metric(s, "mlp", "stopping_distance") / mean_metric(s, "oracle", "stopping_distance") - 1.0, s)
            for s in scenarios
        )
        ok = worst[0] <= 0.02
        lines.append(f"- mlp within 2 % of oracle on every scenario: **{'PASS' if ok else 'FAIL'}** "
                     f"(worst {100 * worst[0]:+.2f} % on {worst[1]})")  # fmt: skip
    if "mlp" in columns and best_fixed:
        ok = totals["mlp"] <= totals[best_fixed]
        lines.append(f"- mlp total no worse than the best fixed ({best_fixed}, {totals[best_fixed]:.1f} m): "
                     f"**{'PASS' if ok else 'FAIL'}** (mlp {totals['mlp']:.1f} m)")  # fmt: skip
    if "mlp" in columns and "uncertainty_aware" in columns:
        lines += ["", "## uncertainty_aware against mlp (scenarios with a high-to-low transition)", "",
                  "| scenario | distance mlp | distance ua | Δ % | peak overshoot mlp | ua |"
                  " overshoot area mlp (s) | ua | locked after transition mlp (s) | ua |",
                  "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
        lower_peak, lower_area, worst_loss = 0, 0, -math.inf
        counted = 0
        for s in scenarios:
            peak_m = mean_metric(s, "mlp", "peak_overshoot_high_to_low")
            if math.isnan(peak_m):
                continue
            counted += 1
            peak_u = mean_metric(s, "uncertainty_aware", "peak_overshoot_high_to_low")
            area_m = mean_metric(s, "mlp", "overshoot_area_high_to_low")
            area_u = mean_metric(s, "uncertainty_aware", "overshoot_area_high_to_low")
            lock_m = mean_metric(s, "mlp", "locked_time_high_to_low")
            lock_u = mean_metric(s, "uncertainty_aware", "locked_time_high_to_low")
            d_m = mean_metric(s, "mlp", "stopping_distance")
            d_u = mean_metric(s, "uncertainty_aware", "stopping_distance")
            loss = d_u / d_m - 1.0
            worst_loss = max(worst_loss, loss)
            lower_peak += peak_u < peak_m - 1e-9
            lower_area += area_u < area_m - 1e-9
            lines.append(f"| {s} | {d_m:.2f} | {d_u:.2f} | {100 * loss:+.2f} | {peak_m:.3f} | {peak_u:.3f} | "
                         f"{area_m:.4f} | {area_u:.4f} | {lock_m:.3f} | {lock_u:.3f} |")  # fmt: skip
        all_loss = max(mean_metric(s, "uncertainty_aware", "stopping_distance")
                       / mean_metric(s, "mlp", "stopping_distance") - 1.0 for s in scenarios)  # fmt: skip
        lines += ["", f"- lower peak overshoot than mlp on {lower_peak} of {counted} scenarios; lower overshoot "
                  f"area on {lower_area} of {counted}",
                  f"- stopping distance loss against mlp: worst {100 * all_loss:+.2f} % over the {len(scenarios)} "
                  f"scenarios (target <= +1 %: **{'PASS' if all_loss <= 0.01 else 'FAIL'}**)"]  # fmt: skip
    if "mlp" in columns:
        fixed_roads = [r for r in ("Dry", "Wet", "Snow") if r in scenarios]
        nus = ", ".join(f"{r} {mean_metric(r, 'mlp', 'normalized_sigma_steady'):.3f}" for r in fixed_roads)
        lines += ["", f"Normalized sigma in steady braking (median after {STEADY_AFTER:g} s, mlp runs): {nus}"]
    lines += ["", "## Other figures (mean over seeds)", "",
              "| scenario | policy | efficiency | set-point RMSE | estimate RMSE | detection (s) | peak slip |"
              " locked (s) | fallback share |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for s in scenarios:
        for col in [c for c in columns if c in ("mlp", "oracle", "uncertainty_aware")] + (
            [best_fixed] if best_fixed else []
        ):
            m = {k: mean_metric(s, col, k) for k in OTHER_FIGURES}
            lines.append(f"| {s} | {col} | {m['braking_efficiency']:.4f} | {_finite(m['setpoint_rmse'])} | "
                         f"{_finite(m['estimate_rmse'])} | {_finite(m['detection_time'])} | {m['peak_slip']:.3f} | "
                         f"{m['locked_time']:.3f} | {m['fallback_fraction']:.3f} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def plot(runs: list[dict], scenarios: list[str], out: Path, columns: list[str], seed: int) -> None:
    """Left-wheel slip, set point and estimate per scenario; stopping distances per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traces = out / "traces"
    traces.mkdir(parents=True, exist_ok=True)
    shown = [c for c in ("oracle", "mlp", "uncertainty_aware", "probe") if c in columns]
    for scenario in scenarios:
        # squeeze=False: with no policy shown the figure is the sigma axes alone, still indexable.
        fig, grid = plt.subplots(len(shown) + 1, 1, figsize=(9, 2.4 * (len(shown) + 1)), sharex=True, squeeze=False)
        axes = grid[:, 0]
        for ax, policy in zip(axes, shown, strict=False):
            run = next(
                (r for r in runs if r["scenario"] == scenario and r["policy"] == policy and r["seed"] == seed), None
            )
            if run is None:
                continue
            tr = run["trace"]
            ax.plot(tr["time"], tr["slip"], lw=0.7, label="slip (true)")
            ax.plot(tr["time"], tr["optimal_slip"], "k--", lw=0.8, label="lambda* (true)")
            ax.plot(tr["time"], tr["setpoint"], lw=0.8, label="set point")
            if "estimate" in tr:
                ax.plot(tr["estimate_time"], tr["estimate"], lw=0.5, alpha=0.7, label="MLP mean")
            ax.set_ylim(0.0, 0.4)
            ax.set_ylabel(policy)
            ax.legend(loc="upper right", fontsize=6)
        ax = axes[-1]
        for policy in shown:
            run = next(
                (r for r in runs if r["scenario"] == scenario and r["policy"] == policy and r["seed"] == seed), None
            )
            if run is not None and "normalized_sigma" in run["trace"]:
                ax.plot(run["trace"]["estimate_time"], run["trace"]["normalized_sigma"], lw=0.6, label=policy)
        ax.set_ylabel("sigma / mean")
        ax.set_xlabel("time since touchdown, s")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=6)
        fig.suptitle(f"{scenario}, seed {seed}, left wheel")
        fig.tight_layout()
        fig.savefig(traces / f"{scenario}.png", dpi=110)
        plt.close(fig)
    fig, ax = plt.subplots(figsize=(11, 4))
    width = 0.8 / len(columns)
    for j, col in enumerate(columns):
        dist = [np.mean([r["metrics"]["stopping_distance"] for r in runs if r["scenario"] == s and r["policy"] == col])
                for s in scenarios]  # fmt: skip
        ax.bar(np.arange(len(scenarios)) + j * width, dist, width, label=col)
    ax.set_xticks(np.arange(len(scenarios)) + 0.4, scenarios)
    ax.set_ylabel("stopping distance, m")
    ax.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(out / "stopping_distance.png", dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "campaign", help="output folder")
    parser.add_argument("--model", type=Path, default=DEFAULT_ESTIMATOR, help="estimator artifact (.npz or .pt)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="sensor-noise and MC-dropout seeds")
    parser.add_argument("--fixed", type=float, nargs="+", default=[0.06, 0.08, 0.10, 0.12, 0.14, 0.17],
                        help="set points of the fixed policy")  # fmt: skip
    parser.add_argument(
        "--policies",
        nargs="+",
        default=["mlp", "oracle", "fixed", "uncertainty_aware", "kalman"],
        choices=POLICIES,
        help="set-point policies (fixed: one run per --fixed set point)",
    )
    parser.add_argument(
        "--scenarios",
        nargs="+",
        default=list(TABLE_I),
        help="scenario names (Table I and the shipped files), scenario .yaml paths, or the groups table_i and"
        f" off_family ({', '.join(OFF_FAMILY)}); default: Table I",
    )
    parser.add_argument(
        "--actuator",
        nargs="+",
        default=["slow"],
        help=f"brake actuator presets, each a separate campaign: {', '.join(ACTUATOR_PRESETS)}",
    )
    parser.add_argument("--workers", type=int, default=2, help="processes, at most 2 (the machine is shared)")
    parser.add_argument("--decimation", type=int, default=EstimatorSettings().decimation, help="estimate every N steps")
    parser.add_argument("--samples", type=int, default=EstimatorSettings().samples, help="MC-dropout passes S")
    args = parser.parse_args(argv)
    try:
        for name in args.actuator:
            check_preset_name(name)
    except ValueError as exc:
        parser.error(f"--actuator: {exc}")
    groups = {"table_i": list(TABLE_I), "off_family": list(OFF_FAMILY)}
    args.scenarios = [name for item in args.scenarios for name in groups.get(item.lower(), [item])]
    for name in args.scenarios:  # refused here, in a second, not in a worker after the model has loaded
        try:
            load_scenario(name)
        except (ValueError, FileNotFoundError) as exc:
            parser.error(f"--scenarios: {exc}")
    workers = max(1, min(args.workers, 2))
    settings = EstimatorSettings(decimation=args.decimation, samples=args.samples)
    notes = []
    model: str | None = str(args.model)
    try:
        load_predictor(args.model, settings.samples, settings.window)
    except ArtifactError as exc:
        model = None
        notes.append(f"no trained model ({exc}): policies {', '.join(ESTIMATE_POLICIES)} not run")
    policies = [p for p in args.policies if model is not None or ESTIMATOR_KIND.get(p) != "mlp"]
    fixed_names = [f"fixed@{x:.2f}" for x in args.fixed] if "fixed" in policies else []
    tasks = []
    for actuator in args.actuator:
        for scenario in args.scenarios:
            for seed in args.seeds:
                for policy in policies:
                    if policy == "fixed":
                        tasks += [(scenario, policy, x, seed, actuator) for x in args.fixed]
                    else:
                        tasks.append((scenario, policy, None, seed, actuator))
    # Long rolls first (snow), so that two workers finish together.
    tasks.sort(key=lambda t: -sum(ch == "S" for ch in t[0].upper()))
    print(f"{len(tasks)} runs on {workers} worker(s) ...", flush=True)
    start = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(workers, initializer=_init_worker, initargs=(model, settings)) as pool:
        runs = []
        for i, run in enumerate(pool.imap_unordered(_run, tasks), 1):
            runs.append(run)
            print(f"[{i}/{len(tasks)}] {run['actuator']:6s} {run['scenario']:4s} {run['policy']:18s} "
                  f"seed {run['seed']}: "
                  f"{run['metrics']['stopping_distance']:.2f} m ({run['wall_s']:.1f} s)", flush=True)  # fmt: skip
    elapsed = time.perf_counter() - start
    notes.append(f"{len(runs)} runs in {elapsed:.0f} s wall on {workers} worker(s)")
    if model is not None:
        digest = hashlib.sha256(Path(model).read_bytes()).hexdigest()[:16]
        notes.append(
            f"model {model} (sha256 {digest}...); estimator every {settings.decimation} steps, S = {settings.samples}"
        )
    args.out.mkdir(parents=True, exist_ok=True)
    payload = {
        "settings": {
            "seeds": args.seeds,
            "actuators": {name: asdict(ACTUATOR_PRESETS[name]) for name in args.actuator},
            "fixed": args.fixed,
            "policies": policies,
            "estimator": asdict(settings),
            "model": model,
            "metrics": asdict(MetricSettings()),
            "controller": asdict(load_controller_config()),
        },  # fmt: skip
        "runs": [{k: v for k, v in r.items() if k != "trace"} for r in runs],
    }
    # The results first: a failing plot must not lose the runs.
    (args.out / "results.json").write_text(json.dumps(strict_json(payload), indent=1, allow_nan=False))
    columns = [p for p in policies if p != "fixed"] + fixed_names
    sections = []
    for actuator in args.actuator:
        mine = [r for r in runs if r["actuator"] == actuator]
        text = summarize(mine, args.scenarios, policies, fixed_names, args.seeds, notes)
        sections.append(text.replace("# Closed-loop campaign", f"# Closed-loop campaign, actuator `{actuator}`", 1))
        plot(mine, args.scenarios, args.out / actuator, columns, args.seeds[0])
    (args.out / "summary.md").write_text("\n".join(sections))
    print((args.out / "summary.md").read_text())
    print(f"wrote {args.out}/summary.md, results.json, and per actuator <actuator>/stopping_distance.png, traces/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
