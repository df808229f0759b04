#!/usr/bin/env python3
"""Slip overshoot after high-to-low friction changes, per set-point policy, for several brake actuators.

    .venv/bin/python scripts/transition_sensitivity.py --out out/transition_sensitivity

Issue #5 asks whether ``uncertainty_aware`` lowers the peak slip overshoot after a
high-to-low change of surface compared with ``mlp``. With the default actuator of
config/p180.yaml every policy, ``oracle`` included, locks the wheel at such a change,
because the brake cannot shed torque as fast as the excess torque stops the wheel
(docs/controller.md, "Gains"). This script runs every Table I scenario with a
high-to-low change (in-process, ``ebrake_bringup.closed_loop``) under ``mlp``,
``uncertainty_aware`` and ``oracle``, once with the default actuator and once with
each faster actuator of ``--actuators`` (first-order lag and rate limit), and reports
per run the peak of lambda - lambda*_new within 1 s of the change, the area above
lambda*_new, the locked time and the stopping distance. Every run uses the same seed
for the sensor noise and the MC-dropout masks, so policies differ only by what they
decide.

Writes ``--out``/summary.md (tables and what each actuator allows) and
``--out``/overshoot.png (peak overshoot per scenario, policy and actuator).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from pathlib import Path

# One BLAS thread: the MC-dropout matmuls are small and the machine is shared.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from campaign import TABLE_I

from ebrake_bringup.closed_loop import run_closed_loop
from ebrake_bringup.metrics import MetricSettings, RunMetrics, compute_metrics
from ebrake_common.actuator import ActuatorParams, load_actuator
from ebrake_common.aircraft import load_aircraft
from ebrake_controller.parameters import load_controller_config
from ebrake_estimator.estimator_artifact import DEFAULT_ESTIMATOR as DEFAULT_ARTIFACT
from ebrake_estimator.pipeline import EstimatorPipeline, EstimatorSettings, load_predictor
from ebrake_sim.plant import LandingConfig
from ebrake_sim.runway import Scenario, load_scenario

POLICIES = ("mlp", "uncertainty_aware", "oracle")
DEFAULT_FAST = ("0.01:100000", "0.005:400000")
"""Faster actuators tried by default, as time_constant [s]:rate_limit [N m/s]."""


def has_high_to_low(scenario: Scenario) -> bool:
    """Whether some wheel meets a surface with a lower peak friction than the one before it."""
    for wheel in range(2):
        peaks = [scenario.curves[segment.surfaces[wheel]].peak_friction for segment in scenario.segments]
        if any(after < before for before, after in zip(peaks, peaks[1:], strict=False)):
            return True
    return False


def parse_actuator(text: str, base: ActuatorParams) -> ActuatorParams:
    """``tau:rate`` (s, N m/s) as an ActuatorParams with the other fields of ``base``."""
    try:
        tau, rate = (float(part) for part in text.split(":"))
    except ValueError as error:
        raise ValueError(f"--actuators entry {text!r} must be time_constant:rate_limit, e.g. 0.005:400000") from error
    return dataclasses.replace(base, time_constant=tau, rate_limit=rate)


def label(actuator: ActuatorParams, default: ActuatorParams) -> str:
    name = f"{actuator.time_constant * 1e3:g} ms, {actuator.rate_limit / 1e3:g} kN m/s"
    return f"{name} (default)" if actuator == default else name


def run_all(
    scenarios: list[str], actuators: list[ActuatorParams], pipeline: EstimatorPipeline, seed: int
) -> dict[tuple[int, str, str], RunMetrics]:
    """Metrics of every (actuator index, scenario, policy)."""
    results = {}
    for index, actuator in enumerate(actuators):
        landing = LandingConfig(actuator=actuator)
        for scenario in scenarios:
            for policy in POLICIES:
                start = time.perf_counter()
                result = run_closed_loop(scenario, load_controller_config(policy=policy), pipeline, None, landing, seed)
                metrics = compute_metrics(result, MetricSettings())
                results[(index, scenario, policy)] = metrics
                print(
                    f"actuator {index} {scenario:4s} {policy:18s} peak overshoot"
                    f" {metrics.peak_overshoot_high_to_low:.4f}, area {metrics.overshoot_area_high_to_low:.4f} s,"
                    f" locked {metrics.locked_time_high_to_low:.3f} s, distance {metrics.stopping_distance:.2f} m"
                    f" ({time.perf_counter() - start:.1f} s)",
                    flush=True,
                )
    return results


def summarize(
    results: dict[tuple[int, str, str], RunMetrics],
    scenarios: list[str],
    labels: list[str],
    seed: int,
) -> str:
    """Markdown: one table per actuator and a line on whether uncertainty_aware beats mlp."""
    lines = [
        "# Slip overshoot after high-to-low changes, by actuator",
        "",
        f"Seed {seed}, in-process closed loop, estimator every 10 steps, S = 500. Peak overshoot: max of"
        " lambda - lambda*_new within 1 s of each high-to-low change (1 - lambda*_new is a locked wheel);"
        " area: integral of max(0, lambda - lambda*_new), s; locked: time with slip > 0.9, s (summed over"
        " wheels and changes); distance: stopping distance, m.",
        "",
    ]
    for index, name in enumerate(labels):
        lines += [
            f"## Actuator {name}",
            "",
            "| scenario | peak mlp | peak unc.-aware | peak oracle | area mlp | area unc.-aware | locked mlp |"
            " locked unc.-aware | distance mlp | distance unc.-aware |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        lower, costs = 0, []
        for scenario in scenarios:
            m, u, o = (results[(index, scenario, policy)] for policy in POLICIES)
            lower += u.peak_overshoot_high_to_low < m.peak_overshoot_high_to_low - 1e-9
            costs.append(u.stopping_distance / m.stopping_distance - 1.0)
            lines.append(
                f"| {scenario} | {m.peak_overshoot_high_to_low:.4f} | {u.peak_overshoot_high_to_low:.4f} |"
                f" {o.peak_overshoot_high_to_low:.4f} | {m.overshoot_area_high_to_low:.4f} |"
                f" {u.overshoot_area_high_to_low:.4f} | {m.locked_time_high_to_low:.3f} |"
                f" {u.locked_time_high_to_low:.3f} | {m.stopping_distance:.2f} | {u.stopping_distance:.2f} |"
            )
        same_as_oracle = sum(
            math.isclose(
                results[(index, s, "mlp")].peak_overshoot_high_to_low,
                results[(index, s, "oracle")].peak_overshoot_high_to_low,
                abs_tol=1e-9,
            )
            for s in scenarios
        )
        lines += [
            "",
            f"uncertainty_aware peak below mlp's on {lower} of {len(scenarios)} scenarios; mlp's peak equals"
            f" oracle's on {same_as_oracle} of {len(scenarios)}; stopping distance of uncertainty_aware"
            f" against mlp {min(costs) * 100:+.2f} % to {max(costs) * 100:+.2f} %.",
            "",
        ]
    return "\n".join(lines)


def plot(results: dict[tuple[int, str, str], RunMetrics], scenarios: list[str], labels: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(len(labels), 1, figsize=(10, 2.8 * len(labels)), sharex=True, squeeze=False)
    x = np.arange(len(scenarios))
    width = 0.27
    for index, (ax, name) in enumerate(zip(axes[:, 0], labels, strict=True)):
        for offset, policy in enumerate(POLICIES):
            peaks = [results[(index, s, policy)].peak_overshoot_high_to_low for s in scenarios]
            ax.bar(x + (offset - 1) * width, peaks, width, label=policy)
        ax.set_ylabel("peak lambda - lambda*_new")
        ax.set_title(f"actuator {name}", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[-1, 0].set_xticks(x, scenarios)
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="upper center", ncols=len(POLICIES), fontsize=9)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.96))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/transition_sensitivity"), help="output folder")
    parser.add_argument("--seed", type=int, default=0, help="sensor-noise and MC-dropout seed")
    parser.add_argument(
        "--actuators", nargs="*", default=list(DEFAULT_FAST), help="faster actuators as time_constant:rate_limit"
    )
    parser.add_argument("--scenarios", nargs="*", default=None, help="default: every Table I one with a drop")
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    base = load_actuator()
    try:
        actuators = [base] + [parse_actuator(text, base) for text in args.actuators]
    except ValueError as error:
        parser.error(str(error))
    scenarios = args.scenarios or [name for name in TABLE_I if has_high_to_low(load_scenario(name))]
    settings = EstimatorSettings()
    predictor = load_predictor(str(DEFAULT_ARTIFACT), settings.samples, settings.window)
    pipeline = EstimatorPipeline(predictor, load_aircraft(), settings)
    results = run_all(scenarios, actuators, pipeline, args.seed)
    labels = [label(actuator, base) for actuator in actuators]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.md").write_text(summarize(results, scenarios, labels, args.seed) + "\n")
    plot(results, scenarios, labels, args.out / "overshoot.png")
    print(f"wrote {args.out / 'summary.md'} and {args.out / 'overshoot.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
