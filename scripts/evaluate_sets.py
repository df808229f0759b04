#!/usr/bin/env python3
"""Evaluate the runtime estimators on three sets never used for training or model selection.

    .venv/bin/python scripts/evaluate_sets.py                       # -> out/estimator_sets/

- (a) the held-out test curves of the artifact's own dataset (the training distribution);
- (b) each road of the standard Burckhardt table, whose neighbourhood the cube dataset leaves out
  (ice, which has no interior peak, only for its out-of-distribution flags);
- (c) curves of friction laws the networks never saw (``ebrake_sim.magic_formula``,
  ``ebrake_sim.kiencke``, where installed), lambda* from their own peak.

Windows are drawn like the training windows (the artifact's sampler and noise). Methods: the
chosen artifact (``--estimator``), the MC-dropout candidate (``--compare``), the constant guess
(the mean training lambda*, the floor every method must beat) and the recursive least squares
baseline of ``ebrake_estimator.rls`` where installed. Per set and road: RMSE, bias, 68/95 %
coverage, mean 95 % interval width, NLL, flagged fraction, per window-slip band; the spread over
``--seeds`` MC seeds. Writes ``report.md``, ``metrics.json``, ``reliability.png`` and
``error_vs_sigma.png`` to ``--out`` (an existing directory is refused unless ``--force``).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ebrake_common.friction import Burckhardt  # noqa: E402
from ebrake_estimator.api import Estimator, load_estimator  # noqa: E402
from ebrake_estimator.artifact_error import ArtifactError  # noqa: E402
from ebrake_estimator.curve_family import CubeConfig  # noqa: E402
from ebrake_estimator.dataset import DatasetConfig, WindowSet, build_split, curve_splits, curve_windows  # noqa: E402
from ebrake_estimator.estimator_artifact import DEFAULT_ESTIMATOR, PAPER_ESTIMATOR  # noqa: E402
from ebrake_estimator.metrics import RELIABILITY_LEVELS, coverage, gaussian_nll, reliability  # noqa: E402

SLIP_BINS = (0.0, 0.01, 0.02, 0.04, 0.08, 0.15, 0.3, 1.01)
"""Edges of the window-slip bands of the per-band table."""
LARGE_ERROR = 0.02
"""|error| above which a window of set (c) should be flagged."""
UNSEEN_LAWS = (("ebrake_sim.magic_formula", "MAGIC_FORMULA_ROADS"), ("ebrake_sim.kiencke", "KIENCKE_ROADS"))
BASELINE = ("ebrake_estimator.rls", "rls_window_estimates")


def optional(module: str, attr: str) -> object | None:
    """``module.attr`` when installed, else None."""
    try:
        return getattr(importlib.import_module(module), attr, None)
    except ModuleNotFoundError:
        return None


def table_roads(dataset: DatasetConfig) -> dict[str, Burckhardt]:
    """The table roads (those the cube excludes, when it does), plus ice when ``ebrake_common.friction`` has it."""
    cube = dataset.cube if dataset.cube is not None else CubeConfig()
    roads = dict(cube.excluded_curves())
    table = optional("ebrake_common.friction", "TABLE_ROADS")
    if isinstance(table, dict) and "ice" in table:
        roads["ice"] = table["ice"]
    return roads


def method_metrics(mean: np.ndarray, sigma: np.ndarray | None, truth: np.ndarray, slip: np.ndarray,
                   flagged: np.ndarray | None) -> dict:  # fmt: skip
    """The figures of one method on one set or road."""
    e = mean - truth
    out = {"n": int(e.size), "rmse": float(np.sqrt(np.mean(e**2))), "bias": float(np.mean(e))}
    if sigma is not None:
        out |= {
            "coverage68": coverage(mean, sigma, truth, 0.68),
            "coverage95": coverage(mean, sigma, truth, 0.95),
            "width95": float(np.mean(2.0 * 1.959964 * sigma)),
            "nll": gaussian_nll(mean, sigma, truth),
        }
    if flagged is not None:
        large = np.abs(e) > LARGE_ERROR
        out["flagged"] = float(np.mean(flagged))
        out["large_error"] = float(np.mean(large))
        out["large_error_flagged"] = float(np.mean(flagged[large])) if large.any() else math.nan
    bands = []
    for lo, hi in zip(SLIP_BINS[:-1], SLIP_BINS[1:], strict=True):
        m = (slip >= lo) & (slip < hi)
        row = {"band": [lo, hi], "n": int(m.sum())}
        if m.any():
            row["rmse"] = float(np.sqrt(np.mean(e[m] ** 2)))
            if sigma is not None:
                row["coverage95"] = coverage(mean[m], sigma[m], truth[m], 0.95)
        bands.append(row)
    out["bands"] = bands
    return out


def evaluate(estimators: dict[str, Estimator], sets: dict[str, dict[str, WindowSet]], constant: float,
             seeds: list[int], baseline) -> dict:  # fmt: skip
    """Metrics of every method on every set and road; MC methods once per seed."""
    results: dict = {}
    for set_name, roads in sets.items():
        for road, ws in roads.items():
            row: dict = {"target": float(ws.target[0]) if len(ws) else math.nan, "windows": len(ws)}
            has_peak = np.isfinite(ws.target).all()
            for name, est in estimators.items():
                runs = []
                for seed in seeds:
                    est.reset(seed)
                    p = est.predict(ws.x)
                    if has_peak:
                        runs.append(method_metrics(p.mean, p.sigma, ws.target, ws.slip, p.out_of_distribution))
                    else:
                        runs.append({"flagged": float(np.mean(p.out_of_distribution))})
                    if seed == seeds[0]:
                        row.setdefault("_first", {})[name] = (p.mean, p.sigma, p.ood_score)
                row[name] = runs
            if has_peak:
                row["constant"] = method_metrics(np.full(len(ws), constant), None, ws.target, ws.slip, None)
                if baseline is not None:
                    row["rls"] = method_metrics(np.asarray(baseline(ws.x)), None, ws.target, ws.slip, None)
            results.setdefault(set_name, {})[road] = row
    return results


def spread(runs: list[dict], key: str) -> str:
    """'lo-hi' over the seeds (one value when they agree to the printed digits)."""
    values = [r[key] for r in runs if key in r and not math.isnan(r[key])]
    if not values:
        return "-"
    lo, hi = f"{min(values):.4f}", f"{max(values):.4f}"
    return lo if lo == hi else f"{lo}-{hi}"


def report(results: dict, methods: list[str], meta: dict) -> str:
    """Markdown tables of the results."""
    lines = ["# Estimator on sets never used for training or selection", ""]
    lines += [f"- {k}: {v}" for k, v in meta.items()]
    for set_name, roads in results.items():
        lines += ["", f"## {set_name}", ""]
        lines.append("| road | lambda* | method | RMSE | bias | cov 68 | cov 95 | width 95 | NLL | flagged | "
                     "flagged of abs(err) > 0.02 |")  # fmt: skip
        lines.append("|---" * 11 + "|")
        for road, row in roads.items():
            for name in methods:
                runs = row[name]
                cells = [spread(runs, k) for k in ("rmse", "bias", "coverage68", "coverage95", "width95", "nll",
                                                    "flagged", "large_error_flagged")]  # fmt: skip
                lines.append(f"| {road} | {row['target']:.4f} | {name} | " + " | ".join(cells) + " |")
            for name in ("constant", "rls"):
                if name in row:
                    r = row[name]
                    lines.append(f"| {road} | {row['target']:.4f} | {name} | {r['rmse']:.4f} | {r['bias']:.4f} |"
                                 + " - |" * 6)  # fmt: skip
        lines += ["", f"Per window-slip band, {methods[0]}, first seed: RMSE / 95 % coverage", ""]
        bands = zip(SLIP_BINS[:-1], SLIP_BINS[1:], strict=True)
        lines.append("| road | " + " | ".join(f"[{lo}, {hi})" for lo, hi in bands) + " |")
        lines.append("|---" * len(SLIP_BINS) + "|")
        for road, row in roads.items():
            first = row[methods[0]][0]
            if "bands" not in first:
                continue
            cells = [f"{b.get('rmse', math.nan):.4f} / {b.get('coverage95', math.nan):.2f} (n {b['n']})"
                     for b in first["bands"]]  # fmt: skip
            lines.append(f"| {road} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plots(results: dict, sets: dict[str, dict[str, WindowSet]], method: str, out: Path) -> None:
    """Reliability diagram and error vs sigma per set, for ``method`` (first seed)."""
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot([0, 1], [0, 1], "k--", lw=0.8, label="ideal")
    fig2, axes = plt.subplots(1, len(results), figsize=(5 * len(results), 4.2), squeeze=False)
    for (set_name, roads), ax2 in zip(results.items(), axes[0], strict=True):
        means, sigmas, truths, scores = [], [], [], []
        for road, row in roads.items():
            ws = sets[set_name][road]
            if not np.isfinite(ws.target).all():
                continue
            mean, sigma, score = row["_first"][method]
            means.append(mean)
            sigmas.append(sigma)
            truths.append(ws.target)
            scores.append(score)
        if not means:
            continue
        m, s, t, o = (np.concatenate(v) for v in (means, sigmas, truths, scores))
        nominal, observed = reliability(m, s, t, RELIABILITY_LEVELS)
        ax.plot(nominal, observed, "o-", ms=3, label=set_name)
        flagged = o >= 1.0
        ax2.loglog(s[~flagged], np.abs(m - t)[~flagged] + 1e-6, ".", ms=1, alpha=0.3, label="not flagged")
        ax2.loglog(s[flagged], np.abs(m - t)[flagged] + 1e-6, ".", ms=1, alpha=0.3, color="C3", label="flagged")
        grid = np.logspace(np.log10(s.min()), np.log10(s.max()), 10)
        ax2.loglog(grid, 1.96 * grid, "k--", lw=0.8, label="1.96 sigma")
        ax2.set(title=set_name, xlabel="predicted sigma", ylabel="|error| of lambda*")
        ax2.legend(loc="upper left", fontsize=7, markerscale=8)
    ax.set(xlabel="nominal coverage", ylabel="observed coverage", title=f"reliability ({method})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "reliability.png", dpi=120)
    fig2.tight_layout()
    fig2.savefig(out / "error_vs_sigma.png", dpi=120)
    plt.close("all")


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--estimator", type=Path, default=DEFAULT_ESTIMATOR, help="the chosen runtime artifact")
    parser.add_argument("--compare", type=Path, default=PAPER_ESTIMATOR, help="the MC-dropout candidate")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "estimator_sets", help="output directory")
    parser.add_argument("--force", action="store_true", help="write into an existing output directory")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="MC seeds")
    parser.add_argument("--stride", type=int, default=10, help="every k-th window of every set")
    parser.add_argument("--samples", type=int, default=500, help="total MC passes S")
    parser.add_argument("--road-windows", type=int, help="windows per copy of a road or law (default: the dataset's)")
    args = parser.parse_args(argv)
    if args.out.exists() and not args.force:
        parser.error(f"{args.out} exists: choose another --out or pass --force (earlier results are kept)")
    if any(s < 0 for s in args.seeds) or args.stride < 1 or (args.road_windows is not None and args.road_windows < 1):
        parser.error("--seeds must be >= 0, --stride and --road-windows >= 1")
    try:
        estimators = {}
        for path in (args.estimator, args.compare):
            est = load_estimator(path, samples=args.samples)
            estimators[f"{est.method} ({path.stem})"] = est
    except (ArtifactError, ValueError) as exc:
        parser.error(str(exc))
    first = next(iter(estimators.values())).artifact
    dataset = DatasetConfig(**first.dataset)
    if any(e.artifact.dataset_hash != first.dataset_hash for e in estimators.values()):
        parser.error("the estimators were built on different datasets")
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    train_targets = [c.optimal_slip for _, c in curve_splits(dataset)["train"]]
    constant = float(np.mean(train_targets))
    sets: dict[str, dict[str, WindowSet]] = {
        "(a) held-out curves": {"test": build_split(dataset, "test").every(args.stride)}
    }
    road_config = dataset if args.road_windows is None else replace(dataset, windows_per_curve=args.road_windows)
    roads = {}
    for i, (name, curve) in enumerate(table_roads(dataset).items()):
        ws = curve_windows(curve, road_config, curve_id=-100 - i).every(args.stride)
        if not curve.b3 > 0.0:
            ws = WindowSet(ws.x, np.full(len(ws), np.nan, np.float32), ws.curve_id, ws.noisy, ws.slip)
        roads[name] = ws
    sets["(b) table roads"] = roads
    laws = {}
    for i, (module, attr) in enumerate(UNSEEN_LAWS):
        family = optional(module, attr)
        for j, (name, law) in enumerate((family or {}).items()):
            laws[name] = curve_windows(law, road_config, curve_id=-200 - 10 * i - j).every(args.stride)
    if laws:
        sets["(c) unseen laws"] = laws
    baseline = optional(*BASELINE)
    results = evaluate(estimators, sets, constant, args.seeds, baseline)
    methods = list(estimators)
    plots(results, sets, methods[0], args.out)
    seconds = time.perf_counter() - start
    meta = {
        "estimator": str(args.estimator),
        "compare": str(args.compare),
        "dataset": f"{dataset.name} ({first.dataset_hash[:12]})",
        "MC seeds": args.seeds,
        "S": args.samples,
        "constant guess (mean training lambda*)": f"{constant:.4f}",
        "RLS baseline": "ebrake_estimator.rls.rls_window_estimates" if baseline else "not installed: column left out",
        "unseen laws": ", ".join(laws) if laws else "none installed: set (c) left out",
        "wall time": f"{seconds:.0f} s",
    }
    (args.out / "report.md").write_text(report(results, methods, meta))
    for roads_ in results.values():
        for row in roads_.values():
            row.pop("_first", None)
    (args.out / "metrics.json").write_text(json.dumps({"meta": meta, "results": results}, indent=1))
    print((args.out / "report.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
