"""Markdown summary and plots of a campaign's rows: distributions, not only totals.

The stopping distance of a landing relative to oracle is d / d_oracle - 1, where d_oracle is the
``oracle`` landing of the same scenario, parameter set and seed (the twin that differs only by
policy); campaigns without oracle landings have no relative figures. Lock times are the
``locked_time`` metric; columns whose name holds ``reacqui`` (re-acquisition, when the metrics
give one) are summarised and plotted alike.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

PRESET_COLUMN = "param.actuator.preset"


def _pct(values: Sequence[float], q: float) -> float:
    return float(np.percentile(values, q)) if len(values) else math.nan


def relative_to_oracle(rows: Sequence[dict]) -> list[tuple[dict, float]]:
    """(row, d / d_oracle - 1) of every ok in-process non-oracle row that has an ok oracle twin."""
    ok = [r for r in rows if r["status"] == "ok" and r["runner"] == "in_process"]
    oracle = {(r["scenario_source"], r["variant"], r["seed"]): r["stopping_distance"] for r in ok
              if r["policy"] == "oracle"}  # fmt: skip
    out = []
    for r in ok:
        twin = oracle.get((r["scenario_source"], r["variant"], r["seed"]))
        if r["policy"] != "oracle" and twin is not None and twin > 0:
            out.append((r, r["stopping_distance"] / twin - 1.0))
    return out


def _table(groups: dict[str, list[float]], header: str, scale: float = 100.0, unit: str = "%") -> list[str]:
    lines = [f"| {header} | n | median {unit} | p10 | p90 | max |", "|---|---|---|---|---|---|"]
    for name, values in groups.items():
        v = [x * scale for x in values if x == x]
        lines.append(f"| {name} | {len(v)} | {_pct(v, 50):+.3f} | {_pct(v, 10):+.3f} | {_pct(v, 90):+.3f} | "
                     f"{max(v) if v else math.nan:+.3f} |")  # fmt: skip
    return lines


def _boxplot(groups: dict[str, list[float]], ylabel: str, title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n, v in groups.items() if any(x == x for x in v)]
    if not names:
        return
    fig, ax = plt.subplots(figsize=(max(6.0, 0.55 * len(names) + 2.0), 4.2))
    ax.boxplot([[x for x in groups[n] if x == x] for n in names], whis=(5, 95), showfliers=True,
               flierprops={"markersize": 2})  # fmt: skip
    ax.set_xticks(
        range(1, len(names) + 1),
        names,
        rotation=45 if len(names) > 6 else 0,
        ha="right" if len(names) > 6 else "center",
        fontsize=8,
    )
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_summary(rows: Sequence[dict], campaign, out: Path, stats=None) -> Path:
    """Write ``summary.md`` and the PNG plots into ``out``; return the summary's path."""
    out = Path(out)
    runners = defaultdict(lambda: [0, 0])
    for r in rows:
        runners[r["runner"]][r["status"] != "ok"] += 1
    lines = [f"# Campaign {campaign.name}", "",
             f"{len(campaign.landings)} landings in the spec; rows: "
             + ", ".join(f"{k} {v[0]} ok / {v[1]} failed" for k, v in sorted(runners.items())), ""]  # fmt: skip
    commits = sorted({r["code_commit"] for r in rows})
    models = sorted({r["model_sha256"] for r in rows})
    lines += [f"- code: {', '.join(commits) or '-'}; model sha256 {', '.join(models) or '-'}..."]
    if stats is not None:
        rate = stats.submitted / stats.wall_s if stats.wall_s > 0 else math.nan
        lines += [f"- this run: {stats.submitted} landings in {stats.wall_s:.1f} s wall ({rate:.3f} landings/s), "
                  f"{stats.skipped} skipped, {stats.failed} failed, {stats.lost} lost to dead workers"]  # fmt: skip
    rel = relative_to_oracle(rows)
    by_policy: dict[str, list[float]] = defaultdict(list)
    for r, x in rel:
        by_policy[r["policy"]].append(x)
    lines += ["", "## Stopping distance relative to oracle (same scenario, parameters and seed)", ""]
    if rel:
        lines += _table(dict(by_policy), "policy")
        _boxplot(dict(by_policy), "stopping distance / oracle - 1", "relative to oracle, per policy",
                 out / "relative_to_oracle.png")  # fmt: skip
    else:
        lines.append("No oracle twins: no relative figures.")
    if rel and any(PRESET_COLUMN in r for r, _ in rel):
        groups: dict[str, list[float]] = defaultdict(list)
        for r, x in rel:
            groups[f"{r.get(PRESET_COLUMN)} / {r['policy']}"].append(x)
        lines += ["", "## Relative to oracle per actuator preset", ""] + _table(
            dict(sorted(groups.items())), "preset / policy"
        )
        _boxplot(dict(sorted(groups.items())), "stopping distance / oracle - 1", "per actuator preset and policy",
                 out / "relative_by_preset.png")  # fmt: skip
    if rel:
        groups = defaultdict(list)
        for r, x in rel:
            groups[f"{r['scenario']} / {r['policy']}"].append(x)
        lines += ["", "## Relative to oracle per runway", ""] + _table(dict(sorted(groups.items())), "runway / policy")
        _boxplot(dict(sorted(groups.items())), "stopping distance / oracle - 1", "per runway and policy",
                 out / "relative_by_runway.png")  # fmt: skip
    ok = [r for r in rows if r["status"] == "ok" and r["runner"] == "in_process"]
    time_columns = ["locked_time"] + sorted({c for r in ok for c in r if "reacqui" in c})
    for column in time_columns:
        groups = defaultdict(list)
        for r in ok:
            if r.get(column) is not None:
                groups[r["policy"]].append(float(r[column]))
        lines += ["", f"## {column} per policy (s)", ""] + _table(dict(groups), "policy", scale=1.0, unit="s")
        _boxplot(dict(groups), f"{column}, s", f"{column} per policy", out / f"{column}.png")
    graph = [r for r in rows if r["runner"] == "graph"]
    if graph:
        lines += ["", "## Graph runs against their in-process twins (same worker)", "",
                  "| key | scenario | policy | seed | graph distance (m) | in-process (m) | equal |",
                  "|---|---|---|---|---|---|---|"]  # fmt: skip
        for r in graph:
            graph_d, twin_d = r["stopping_distance"], r["twin_stopping_distance"]
            lines.append(f"| {r['key'][:12]} | {r['scenario']} | {r['policy']} | {r['seed']} | "
                         f"{graph_d!r} | {twin_d!r} | {r['twin_equal']} |")  # fmt: skip
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        lines += ["", f"## Failed rows ({len(failed)}; first 10)", ""]
        lines += [f"- {r['key'][:12]} {r['runner']} {r['scenario']} {r['policy']} seed {r['seed']}: "
                  f"{r['error'].splitlines()[-1] if r['error'] else '?'}" for r in failed[:10]]  # fmt: skip
    path = out / "summary.md"
    path.write_text("\n".join(lines) + "\n")
    return path
