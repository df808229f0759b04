#!/usr/bin/env python3
"""What the probe does to one landing: set points, friction used and speed, against mlp and oracle, in one figure.

Runs the landing in process three times (``oracle``, ``mlp``, ``probe``; same seed, so the same sensor noise and
MC-dropout masks) and writes into ``--out`` (a new or empty folder):

- ``probe.png``: per wheel, the true lambda*, the mlp and probe set points and the probe's true slip; per wheel,
  the friction used over the friction available, mu / mu* (50 ms means); speed over distance for the three;
- ``summary.md``: stopping distances and their gaps to oracle.

Every argument is checked before anything runs; a wrong one is one line on stderr and exit status 2.

Example::

    python scripts/plot_probe.py --scenario OffSplit --actuator slow
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ebrake_bringup.cli import OneLineParser, seed
from ebrake_sim.actuator_presets import ACTUATOR_PRESETS
from ebrake_sim.runway import load_scenario

POLICIES = ("oracle", "mlp", "probe")
SMOOTH_S = 0.05
"""Width of the moving mean of mu / mu*, s (the dither's half period is 0.08 s)."""


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="OffSplit", help="scenario name (e.g. OffLaws) or YAML path")
    parser.add_argument("--actuator", default="slow", choices=list(ACTUATOR_PRESETS), help="brake actuator preset")
    parser.add_argument("--seed", type=seed, default=0, help="seed of sensor noise and MC dropout (>= 0)")
    parser.add_argument("--out", type=Path, default=None, help="new or empty folder (default out/probe/<run>)")
    args = parser.parse_args(argv)
    try:
        args.scenario_obj = load_scenario(args.scenario)
    except (ValueError, FileNotFoundError, OSError) as exc:
        parser.error(f"--scenario: {exc}")
    if args.out is None:
        args.out = Path("out") / "probe" / f"{args.scenario_obj.name}_{args.actuator}_s{args.seed}"
    if args.out.exists() and (not args.out.is_dir() or any(args.out.iterdir())):
        parser.error(f"--out {args.out}: exists and is not an empty folder; choose a new one (nothing is replaced)")
    return args


def _smooth(values: np.ndarray, dt: float) -> np.ndarray:
    n = max(1, round(SMOOTH_S / dt))
    kernel = np.ones(n) / n
    return np.convolve(np.nan_to_num(values, nan=0.0), kernel, mode="same")


def plot(runs: dict, title: str, path: Path) -> None:
    """The figure of ``runs`` (policy -> ClosedLoopResult) into ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(12, 9), gridspec_kw={"height_ratios": [2, 1.2, 1.2]})
    colors = {"oracle": "k", "mlp": "tab:blue", "probe": "tab:orange"}
    for wheel, name in enumerate(("left", "right")):
        ax = axes[0, wheel]
        truth = runs["oracle"].landing
        ax.plot(truth.time, truth.optimal_slip[:, wheel], "k--", lw=1.0, label="lambda* (true)")
        for policy in ("mlp", "probe"):
            r = runs[policy]
            ax.plot(r.landing.time, r.setpoint[:, wheel], color=colors[policy], lw=0.7, label=f"{policy} set point")
        probe = runs["probe"].landing
        ax.plot(probe.time, probe.slip[:, wheel], color="tab:red", lw=0.4, alpha=0.5, label="probe slip (true)")
        ax.set_ylim(0.0, 0.35)
        ax.set_title(f"{name} wheel")
        ax.set_ylabel("slip")
        ax = axes[1, wheel]
        for policy in POLICIES:
            land = runs[policy].landing
            ratio = land.friction[:, wheel] / land.peak_friction[:, wheel]
            ax.plot(land.time, _smooth(ratio, land.dt), color=colors[policy], lw=0.8, label=policy)
        ax.set_ylim(0.8, 1.01)
        ax.set_ylabel(f"mu / mu*, {SMOOTH_S * 1e3:.0f} ms mean")
        ax.set_xlabel("time since touchdown, s")
    for ax in axes[0:2].ravel():
        ax.legend(loc="lower right", fontsize=7)
    ax = axes[2, 0]
    for policy in POLICIES:
        land = runs[policy].landing
        ax.plot(land.position, land.speed, color=colors[policy], lw=0.9,
                label=f"{policy}: {land.stopping_distance:.1f} m")  # fmt: skip
    ax.set_xlabel("distance, m")
    ax.set_ylabel("speed, m/s")
    ax.legend(fontsize=7)
    axes[2, 1].axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    from ebrake_bringup.closed_loop import run_closed_loop
    from ebrake_common.aircraft import load_aircraft
    from ebrake_controller.parameters import load_controller_config
    from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor

    pipeline = EstimatorPipeline(load_predictor(), load_aircraft())
    runs = {
        policy: run_closed_loop(
            args.scenario_obj,
            load_controller_config(policy=policy),
            None if policy == "oracle" else pipeline,
            seed=args.seed,
            actuator=args.actuator,
        )
        for policy in POLICIES
    }
    args.out.mkdir(parents=True, exist_ok=True)
    name = args.scenario_obj.name
    plot(
        runs,
        f"{name}, actuator {args.actuator}, seed {args.seed}: probe against mlp and oracle",
        args.out / "probe.png",
    )
    oracle = runs["oracle"].landing.stopping_distance
    lines = [f"# {name}, actuator `{args.actuator}`, seed {args.seed}", "",
             "| policy | stopping distance (m) | over oracle |", "|---|---|---|"]  # fmt: skip
    for policy in POLICIES:
        d = runs[policy].landing.stopping_distance
        lines.append(f"| {policy} | {d:.2f} | {100 * (d / oracle - 1):+.2f} % |")
    (args.out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {args.out}/probe.png and summary.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
