#!/usr/bin/env python3
"""Does /friction_estimate say when it cannot be trusted? The tire evidence against the OOD score, in closed loop.

Runs in-process closed-loop landings (the estimator node's pipeline, bit-equal to the graph) for each policy,
runway and seed, and scores every usable estimate of both wheels against the true lambda* under the wheel:

- *wrong*: |estimate - lambda*| > ``--tolerance`` (0.02, the issue's threshold);
- *detection*: the share of wrong estimates that are flagged, by the tire evidence (``contradicted``), by the
  learned OOD score (``out_of_distribution``) and by either; *false alarm*: the share of right ones flagged;
- *informative*: the share of estimates whose tire interval (peak_low, peak_high) is not (0, 1); *coverage*: the
  share of those where lambda* lies inside it; *width*: its median where both bounds are set.

Seed 0 is the one the evidence's defaults were chosen on (docs/estimator.md, "Tire evidence"); seeds 1-4 are
reported apart as the held-out figures. Writes into ``--out`` (a new or empty folder): ``results.json`` (every
landing's figures), ``summary.md`` (per runway and family, held-out seeds), ``evidence.png`` (detection and
false alarms per runway) and ``trace.png`` (one landing: estimate, truth, tire interval, contradictions).

Every argument is checked before anything runs; a wrong one is one line on stderr and exit status 2.

Example::

    python scripts/tire_evidence.py --out out/tire_evidence
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from ebrake_bringup.cli import OneLineParser, seed
from ebrake_sim.actuator_presets import ACTUATOR_PRESETS
from ebrake_sim.runway import OFF_FAMILY

TABLE_I = ("Snow", "Wet", "Dry", "SDS", "WSW", "DSD", "SWS", "WDW", "DWD", "SWD", "WDS", "DSW", "DW", "WD", "SD")
POLICIES = ("mlp", "probe")
TUNING_SEED = 0
FLAGS = {"tire": "contradicted", "ood": "out_of_distribution", "either": "either"}
"""Flags scored: the tire evidence, the learned OOD score, and either (what a consumer distrusting both sees)."""


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="new or empty folder")
    parser.add_argument("--seeds", type=seed, nargs="+", default=[0, 1, 2, 3, 4], help="seeds (>= 0)")
    parser.add_argument("--policies", nargs="+", default=list(POLICIES), help=f"set-point policies ({POLICIES})")
    parser.add_argument("--scenarios", nargs="+", default=[*TABLE_I, *OFF_FAMILY], help="runway names")
    parser.add_argument("--actuator", default="slow", choices=list(ACTUATOR_PRESETS), help="brake actuator preset")
    parser.add_argument("--tolerance", type=float, default=0.02, help="|error| above which an estimate is wrong")
    parser.add_argument("--trace", default="OffSplit", help="runway of trace.png (probe, first seed)")
    args = parser.parse_args(argv)
    from ebrake_controller.setpoint import POLICIES as KNOWN
    from ebrake_sim.runway import load_scenario

    for policy in args.policies:
        if policy not in KNOWN:
            parser.error(f"--policies: {policy!r} is not one of {', '.join(KNOWN)}")
    for name in {*args.scenarios, args.trace}:
        try:
            load_scenario(name)
        except (ValueError, FileNotFoundError, OSError) as exc:
            parser.error(f"--scenarios: {exc}")
    if not (math.isfinite(args.tolerance) and 0.0 < args.tolerance < 1.0):
        parser.error(f"--tolerance must be in (0, 1), got {args.tolerance}")
    if args.out.exists() and (not args.out.is_dir() or any(args.out.iterdir())):
        parser.error(f"--out {args.out}: exists and is not an empty folder; choose a new one (nothing is replaced)")
    return args


def tick_table(result) -> dict[str, np.ndarray]:
    """Usable estimates of a closed-loop result, both wheels flattened: estimate, truth, bounds and flags."""
    from ebrake_estimator.estimate import USABLE_STATUSES

    e, landing = result.estimates, result.landing
    rows = np.searchsorted(landing.step, e.step)
    usable = np.isin(e.status, list(USABLE_STATUSES))
    return {
        "estimate": e.optimal_slip[usable],
        "truth": landing.optimal_slip[rows][usable],
        "low": e.peak_low[usable],
        "high": e.peak_high[usable],
        "contradicted": e.contradicted[usable],
        "out_of_distribution": e.out_of_distribution[usable],
        "either": (e.contradicted | e.out_of_distribution)[usable],
    }


def figures(table: dict[str, np.ndarray], tolerance: float) -> dict[str, float | int]:
    """Detection, false alarms, informative share, coverage and width of one tick table (NaN where undefined)."""
    wrong = np.abs(table["estimate"] - table["truth"]) > tolerance
    informative = (table["low"] > 0.0) | (table["high"] < 1.0)
    both = (table["low"] > 0.0) & (table["high"] < 1.0)
    covered = (table["low"] < table["truth"]) & (table["truth"] < table["high"])

    def share(mask: np.ndarray, of: np.ndarray) -> float:
        return float(mask[of].mean()) if of.any() else math.nan

    out: dict[str, float | int] = {"estimates": int(len(wrong)), "wrong": int(wrong.sum())}
    for name, field in FLAGS.items():
        out[f"{name}_detection"] = share(table[field], wrong)
        out[f"{name}_false_alarm"] = share(table[field], ~wrong)
    out["informative"] = share(informative, np.ones_like(informative))
    out["coverage"] = share(covered, informative)
    out["width"] = float(np.median((table["high"] - table["low"])[both])) if both.any() else math.nan
    return out


def _pool(tables: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {key: np.concatenate([t[key] for t in tables]) for key in tables[0]}


def _run(pipeline, scenario: str, policy: str, seed_value: int, actuator: str):
    from ebrake_bringup.closed_loop import run_closed_loop
    from ebrake_controller.parameters import load_controller_config

    # run_closed_loop resets the pipeline and reseeds its masks: one pipeline serves every landing.
    config = load_controller_config(policy=policy)
    return run_closed_loop(scenario, config, pipeline, seed=seed_value, actuator=actuator)


def _fmt(value: float | int) -> str:
    if isinstance(value, int):
        return str(value)
    return "-" if math.isnan(value) else f"{value:.3f}"


def _span(values: list[float]) -> str:
    """``min-max`` of the defined values, ``-`` when none is."""
    defined = [v for v in values if not math.isnan(v)]
    return f"{_fmt(min(defined))}-{_fmt(max(defined))}" if defined else "-"


def summary(tables: dict, args: argparse.Namespace) -> str:
    """Markdown: per policy, runway and family, pooled over the held-out seeds (and the tuning seed apart)."""
    held = [k for k in args.seeds if k != TUNING_SEED] or list(args.seeds)
    columns = ("estimates", "wrong", "tire_detection", "tire_false_alarm", "ood_detection", "ood_false_alarm",
               "either_detection", "either_false_alarm", "informative", "coverage", "width")  # fmt: skip
    lines = [
        "# Tire evidence against the OOD score, closed loop, in process",
        "",
        f"Actuator `{args.actuator}`; wrong: |estimate - lambda*| > {args.tolerance}; seeds {held} (held out; "
        f"the defaults were chosen on seed {TUNING_SEED}). Detection: share of wrong estimates flagged; false "
        "alarm: share of right ones flagged; informative: tire interval not (0, 1); coverage: lambda* inside it.",
    ]
    for policy in args.policies:
        lines += ["", f"## `{policy}`", "", "| runway | " + " | ".join(columns) + " |",
                  "|---" * (len(columns) + 1) + "|"]  # fmt: skip
        groups = [(s, [s]) for s in args.scenarios]
        groups += [("**Table I**", [s for s in args.scenarios if s not in OFF_FAMILY]),
                   ("**off family**", [s for s in args.scenarios if s in OFF_FAMILY])]  # fmt: skip
        for label, members in groups:
            chosen = [tables[(policy, s, k)] for s in members for k in held]
            if not chosen:
                continue
            f = figures(_pool(chosen), args.tolerance)
            lines.append(f"| {label} | " + " | ".join(_fmt(f[c]) for c in columns) + " |")
        lines.append("")
        for label, members in groups[-2:]:
            per_seed = [figures(_pool([tables[(policy, s, k)] for s in members]), args.tolerance) for k in held]
            if not members:
                continue
            spread = "; ".join(
                f"{key.replace('_', ' ')} {_span([f[key] for f in per_seed])}"
                for key in ("tire_detection", "tire_false_alarm", "either_detection", "either_false_alarm", "coverage")
            )
            lines.append(f"Per held-out seed, {label.strip('*')}: {spread}.")
        tuning = [tables[(policy, s, TUNING_SEED)] for s in args.scenarios if (policy, s, TUNING_SEED) in tables]
        if tuning and held != list(args.seeds):
            off = [tables[(policy, s, TUNING_SEED)] for s in args.scenarios if s in OFF_FAMILY]
            f = figures(_pool(off), args.tolerance) if off else None
            if f is not None:
                lines.append(f"\nTuning seed {TUNING_SEED}, off family: tire detection {_fmt(f['tire_detection'])}, "
                             f"false alarm {_fmt(f['tire_false_alarm'])}, coverage {_fmt(f['coverage'])}.")  # fmt: skip
    return "\n".join(lines) + "\n"


def plot_rates(tables: dict, args: argparse.Namespace, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    held = [k for k in args.seeds if k != TUNING_SEED] or list(args.seeds)
    fig, axes = plt.subplots(len(args.policies), 1, figsize=(12, 3.6 * len(args.policies)), squeeze=False)
    x = np.arange(len(args.scenarios))
    for ax, policy in zip(axes[:, 0], args.policies, strict=True):
        rows = [figures(_pool([tables[(policy, s, k)] for k in held]), args.tolerance) for s in args.scenarios]
        for offset, (key, label, color) in enumerate(
            (
                ("tire_detection", "tire: wrong estimates flagged", "tab:red"),
                ("tire_false_alarm", "tire: right estimates flagged", "tab:pink"),
                ("ood_detection", "OOD score: wrong estimates flagged", "tab:blue"),
                ("ood_false_alarm", "OOD score: right estimates flagged", "tab:cyan"),
            )
        ):
            values = [np.nan_to_num(r[key], nan=0.0) for r in rows]
            ax.bar(x + (offset - 1.5) * 0.2, values, width=0.2, color=color, label=label)
        ax.set_xticks(x, args.scenarios, rotation=45, ha="right")
        ax.set_ylim(0.0, 1.0)
        ax.set_ylabel("share of estimates")
        ax.set_title(f"policy {policy}, actuator {args.actuator}, seeds {held}")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_trace(result, title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    e, landing = result.estimates, result.landing
    fig, axes = plt.subplots(2, 1, figsize=(12, 7), sharex=True)
    for wheel, ax in enumerate(axes):
        low, high = e.peak_low[:, wheel], e.peak_high[:, wheel]
        ax.fill_between(e.time, low, np.minimum(high, 0.5), color="tab:green", alpha=0.2, step="post",
                        label="tire interval (peak_low, peak_high)")  # fmt: skip
        ax.plot(landing.time, landing.optimal_slip[:, wheel], "k--", lw=1.0, label="lambda* (true)")
        ax.plot(e.time, e.optimal_slip[:, wheel], color="tab:blue", lw=0.9, label="estimate")
        ax.plot(landing.time, result.setpoint[:, wheel], color="tab:orange", lw=0.5, alpha=0.7, label="set point")
        hit = e.contradicted[:, wheel]
        ax.plot(e.time[hit], e.optimal_slip[hit, wheel], "rx", ms=3, label="contradicted")
        ax.set_ylim(0.0, 0.5)
        ax.set_ylabel("slip")
        ax.set_title(f"{('left', 'right')[wheel]} wheel")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axes[-1].set_xlabel("time, s")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    from ebrake_common.aircraft import load_aircraft
    from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor

    pipeline = EstimatorPipeline(load_predictor(), load_aircraft())
    tables, rows, trace = {}, [], None
    started = time.monotonic()
    for policy in args.policies:
        for scenario in args.scenarios:
            for k in args.seeds:
                result = _run(pipeline, scenario, policy, k, args.actuator)
                tables[(policy, scenario, k)] = tick_table(result)
                rows.append({"policy": policy, "scenario": scenario, "seed": k, "actuator": args.actuator,
                             "stopping_distance": result.landing.stopping_distance,
                             **figures(tables[(policy, scenario, k)], args.tolerance)})  # fmt: skip
                if policy == "probe" and scenario == args.trace and trace is None:
                    trace = result
        print(f"[tire_evidence] {policy}: {len(args.scenarios) * len(args.seeds)} landings, "
              f"{time.monotonic() - started:.0f} s", file=sys.stderr)  # fmt: skip
    strict = [{key: None if isinstance(v, float) and math.isnan(v) else v for key, v in row.items()} for row in rows]
    (args.out / "results.json").write_text(json.dumps(strict, indent=1, allow_nan=False))
    (args.out / "summary.md").write_text(summary(tables, args))
    plot_rates(tables, args, args.out / "evidence.png")
    if trace is not None:
        title = f"{args.trace}, probe, actuator {args.actuator}, seed {args.seeds[0]}"
        plot_trace(trace, title, args.out / "trace.png")
    print((args.out / "summary.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
