#!/usr/bin/env python3
"""Issue-13 targets from campaign results, per actuator preset, with paired policy comparisons.

    .venv/bin/python scripts/campaign.py --out out/campaign_fast --actuator fast --policies mlp oracle kalman
    .venv/bin/python scripts/compare_presets.py out/campaign_fast out/campaign_medium --out out/presets

Reads each folder's ``results.json`` (any mix of actuators, scenarios, seeds; a later folder's run
replaces an earlier one of the same preset, scenario, policy and seed) and writes to
``--out`` (created; existing files of the same name are replaced, nothing else is touched):
``targets.md`` (the targets checked, per preset) and ``reacquire.png`` (re-acquisition and
locked time after high-to-low changes, per scenario, policy and preset). A pair is one
(preset, scenario, seed) run of two policies with the same noise and MC-dropout seed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from ebrake_sim.runway import OFF_FAMILY

CHALLENGERS = ("uncertainty_aware", "kalman", "probe")
"""The policies compared with mlp pair by pair: the two that use the estimator's sigma, and the probe (the
tire's answer to a dither, judged against its own noise)."""
PAIR_FIGURES = ("reacquire_time_high_to_low", "locked_time_high_to_low")
TABLE_FIGURES = ("stopping_distance", "reacquire_time_high_to_low", "locked_time_high_to_low", "lock_count_high_to_low",
                 "second_peak_high_to_low", "friction_ratio_high_to_low")  # fmt: skip


def _load(folders: list[Path]) -> list[dict]:
    """Every run of the folders; a later folder's run replaces an earlier one of the same preset, scenario,
    policy and seed (so that one policy can be rerun, for example with another parameter, and compared)."""
    runs: dict[tuple, dict] = {}
    for folder in folders:
        path = folder / "results.json"
        if not path.is_file():
            raise FileNotFoundError(f"{path} does not exist (run scripts/campaign.py --out {folder} first)")
        for run in json.loads(path.read_text())["runs"]:
            runs[(run["actuator"], run["scenario"], run["policy"], run["seed"])] = run
    return list(runs.values())


def _number(value: object) -> float:
    """A metric as a float: null is NaN, the strings "inf"/"-inf" are infinities."""
    if value is None:
        return math.nan
    if isinstance(value, str):
        return math.inf if value == "inf" else -math.inf
    return float(value)


def _lower_share(pairs: list[tuple[float, float]]) -> tuple[int, int]:
    """(pairs where the first is strictly lower, pairs compared); ties (0 = 0 locked time) are not lower."""
    lower = sum(a < b for a, b in pairs)
    return lower, len(pairs)


def _oracle_gap(
    by: dict, preset: str, scenarios: list[str], seeds: list[int], policy: str, family: str, bound: float
) -> str:
    """One target line: ``policy`` within ``bound`` of oracle's stopping distance on every scenario and seed."""
    gaps = [(by[(preset, s, policy, k)]["metrics"]["stopping_distance"]
             / by[(preset, s, "oracle", k)]["metrics"]["stopping_distance"] - 1.0, s, k)
            for s in scenarios for k in seeds]  # fmt: skip
    worst = max(gaps)
    means = {s: np.mean([g for g, x, _ in gaps if x == s]) for s in scenarios}
    spread = f"per-scenario means {100 * min(means.values()):+.2f} to {100 * max(means.values()):+.2f} %"
    verdict = "PASS" if worst[0] <= bound else "FAIL"
    return (
        f"- {policy} within {100 * bound:.0f} % of oracle on every {family} scenario and seed: **{verdict}** "
        f"(worst {100 * worst[0]:+.2f} % on {worst[1]} seed {worst[2]}; {spread})"
    )


def targets(runs: list[dict], recommended: str) -> str:
    """Markdown: the targets of issue 13 per preset."""
    by = {(r["actuator"], r["scenario"], r["policy"], r["seed"]): r for r in runs}
    presets = sorted({r["actuator"] for r in runs}, key=["slow", "medium", "fast"].index)
    lines = ["# Issue 13 targets per actuator preset", ""]
    lines.append(f"Recommended policy: `{recommended}`. Pairs: same preset, scenario and seed.")
    for preset in presets:
        mine = [r for r in runs if r["actuator"] == preset]
        scenarios = sorted({r["scenario"] for r in mine})
        seeds = sorted({r["seed"] for r in mine})
        policies = sorted({r["policy"] for r in mine})
        lines += ["", f"## `{preset}` ({len(scenarios)} scenarios x {len(seeds)} seeds: {', '.join(policies)})", ""]
        if {recommended, "oracle"} <= set(policies):
            for family, members, bound in (
                ("Table I", [x for x in scenarios if x not in OFF_FAMILY], 0.01),
                ("off-family", [x for x in scenarios if x in OFF_FAMILY], 0.02),
            ):
                if members:
                    lines.append(_oracle_gap(by, preset, members, seeds, recommended, family, bound))
        # Runs whose runway has a high-to-low change (the others have no such figure).
        rec = [r for r in mine if r["policy"] == recommended and r["metrics"]["reacquire_time_high_to_low"] is not None]
        locked = [(r["scenario"], r["seed"]) for r in rec if r["metrics"]["lock_count_high_to_low"] > 0]
        lines.append(f"- no lock at any high-to-low change under {recommended}: "
                     f"**{'PASS' if not locked else 'FAIL'}** ({len(locked)} of {len(rec)} runs lock)")  # fmt: skip
        unsafe = [r for r in mine if not r["metrics"]["tire_safe"]]
        longest = max((_number(r["metrics"]["longest_lock_at_speed"]) for r in mine), default=math.nan)
        lines.append(f"- no wheel locked > 300 ms above 10 m/s (every policy): **{'PASS' if not unsafe else 'FAIL'}** "
                     f"(longest {longest * 1e3:.0f} ms)")  # fmt: skip
        if "mlp" in policies:
            keys = [(s, k) for s in scenarios for k in seeds
                    if by[(preset, s, "mlp", k)]["metrics"]["reacquire_time_high_to_low"] is not None]  # fmt: skip
            unlocked = sum(
                _number(by[(preset, s, "mlp", k)]["metrics"]["locked_time_high_to_low"]) == 0 for s, k in keys
            )
            reach = len(keys) - unlocked
            verdict = "the 80 % target cannot be met" if reach < 0.8 * len(keys) else "not a bound on the 80 % target"
            lines.append(f"- mlp's locked time is 0 on {unlocked} of {len(keys)} high-to-low pairs: no policy can be "
                         f"lower there, so at most {reach}/{len(keys)} can be lower ({verdict})")  # fmt: skip
        for policy in [p for p in (*CHALLENGERS, "oracle") if p in policies and "mlp" in policies]:
            parts = []
            for figure in PAIR_FIGURES:
                pairs = [(_number(by[(preset, s, policy, k)]["metrics"][figure]),
                          _number(by[(preset, s, "mlp", k)]["metrics"][figure])) for s, k in keys]  # fmt: skip
                lower, n = _lower_share(pairs)
                parts.append(f"{figure.removesuffix('_high_to_low').replace('_', ' ')} lower on {lower}/{n}")
            cost = max((by[(preset, s, policy, k)]["metrics"]["stopping_distance"]
                        / by[(preset, s, "mlp", k)]["metrics"]["stopping_distance"] - 1.0 for s, k in keys),
                       default=math.nan)  # fmt: skip
            lines.append(f"- {policy} against mlp (high-to-low pairs): {'; '.join(parts)}; "
                         f"distance worst {100 * cost:+.2f} %")  # fmt: skip
        lines += ["", "| scenario | policy | distance (m) | re-acquired after (s) | locked (wheel-s) | locks | "
                  "second peak | friction ratio |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for s in scenarios:
            for policy in policies:
                rows = [by[(preset, s, policy, k)]["metrics"] for k in seeds]
                mean = {f: np.mean([_number(m[f]) for m in rows]) for f in TABLE_FIGURES}
                lines.append(f"| {s} | {policy} | {mean['stopping_distance']:.2f} | "
                             f"{mean['reacquire_time_high_to_low']:.3f} | {mean['locked_time_high_to_low']:.3f} | "
                             f"{mean['lock_count_high_to_low']:.1f} | {mean['second_peak_high_to_low']:.3f} | "
                             f"{mean['friction_ratio_high_to_low']:.3f} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def plot(runs: list[dict], out: Path) -> None:
    """Re-acquisition and locked time after high-to-low changes, per scenario, policy and preset."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    presets = sorted({r["actuator"] for r in runs}, key=["slow", "medium", "fast"].index)
    policies = sorted({r["policy"] for r in runs})
    scenarios = sorted({r["scenario"] for r in runs})
    fig, axes = plt.subplots(2, len(presets), figsize=(5 * len(presets), 7), sharey="row", squeeze=False,
                             layout="constrained")  # fmt: skip
    width = 0.8 / len(policies)
    for j, preset in enumerate(presets):
        for row, figure in enumerate(PAIR_FIGURES):
            ax = axes[row, j]
            for i, policy in enumerate(policies):
                values = defaultdict(list)
                for r in runs:
                    if r["actuator"] == preset and r["policy"] == policy:
                        values[r["scenario"]].append(_number(r["metrics"][figure]))
                ax.bar(np.arange(len(scenarios)) + i * width, [np.mean(values[s]) if values[s] else math.nan
                       for s in scenarios], width, label=policy)  # fmt: skip
            ax.set_xticks(np.arange(len(scenarios)) + 0.4 - width / 2, scenarios, fontsize=8)
            ax.set_title(f"actuator {preset}", fontsize=10)
            ax.grid(alpha=0.3, axis="y")
        axes[0, j].set_ylabel("re-acquired after (s)" if j == 0 else "")
        axes[1, j].set_ylabel("locked (wheel-seconds)" if j == 0 else "")
    axes[0, -1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.suptitle("After high-to-low surface changes (worst change of each run, mean over seeds)", fontsize=11)
    fig.savefig(out / "reacquire.png", dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folders", type=Path, nargs="+", help="campaign output folders (with results.json)")
    parser.add_argument("--out", type=Path, default=Path("out/presets"), help="output folder")
    parser.add_argument("--recommended", default="mlp", help="the policy the README recommends")
    args = parser.parse_args(argv)
    try:
        runs = _load(args.folders)
    except (FileNotFoundError, ValueError) as exc:
        parser.error(str(exc))
    if args.recommended not in {r["policy"] for r in runs}:
        parser.error(f"--recommended {args.recommended!r} is not among the runs' policies")
    args.out.mkdir(parents=True, exist_ok=True)
    text = targets(runs, args.recommended)
    (args.out / "targets.md").write_text(text)
    plot(runs, args.out)
    print(text)
    print(f"wrote {args.out}/targets.md, reacquire.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
