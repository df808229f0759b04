#!/usr/bin/env python3
"""Evaluate the optimal-slip MLP artifact on held-out curves and the reference roads, next to a baseline.

    .venv/bin/python scripts/evaluate_estimator.py            # committed artifact -> out/estimator_eval/

Writes ``report.md``, ``metrics.json`` and PNG plots to ``--out``. The dataset
is regenerated from the settings stored in the artifact (and checked against
its hash), so the held-out curves are exactly those the artifact never saw.

A baseline is any callable mapping raw windows (N, 2 n) to lambda* estimates
(N,); ``--baseline module:function`` picks one, by default the least-squares
estimator of ``ebrake_estimator.baseline`` when that module exists.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from ebrake_estimator.artifact import DEFAULT_ARTIFACT, SlipArtifact, load_artifact  # noqa: E402
from ebrake_estimator.calibration import mc_dropout  # noqa: E402
from ebrake_estimator.dataset import DATASET_CONFIGS, DatasetConfig, WindowSet, build_split, road_windows  # noqa: E402
from ebrake_estimator.metrics import LOW_SLIP, reliability, summarize  # noqa: E402

Estimator = Callable[[np.ndarray], np.ndarray]
BRAKING_RANGE = (0.02, 0.3)
"""Window slips where the wheel sits during controlled braking, dimensionless (reported separately)."""
DEFAULT_BASELINE = "ebrake_estimator.baseline:baseline_estimate_windows"
SLIP_BINS = (0.0, 0.01, 0.02, 0.04, 0.08, 0.15, 0.3, 1.01)
"""Edges of the window-slip bins of the per-bin table (the last edge above 1 so slip 1 is in a bin)."""


def resolve_baseline(spec: str | None) -> tuple[str, Estimator | None]:
    """Callable named by ``module:function`` (None, with the reason, when absent or not requested)."""
    if spec is None or spec.lower() == "none":
        return "not requested", None
    module_name, _, attr = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError:
        return f"{module_name} not found", None
    estimator = getattr(module, attr, None)
    if not callable(estimator):
        return f"{module_name} has no callable {attr!r}", None
    return spec, estimator


def evaluate_set(
    name: str,
    ws: WindowSet,
    artifact: SlipArtifact,
    samples: int,
    seed: int,
    baseline: Estimator | None,
) -> dict:
    """MC-dropout prediction, metrics before/after calibration and the baseline's metrics for one window set."""
    start = time.perf_counter()
    mean, var = mc_dropout(artifact.model, ws.x, samples=samples, seed=seed)
    mlp_seconds = time.perf_counter() - start
    std_before, std_after = artifact.uncalibrated.std(var, ws.slip), artifact.calibration.std(var, ws.slip)
    in_range = (ws.slip >= BRAKING_RANGE[0]) & (ws.slip <= BRAKING_RANGE[1])
    out = {
        "windows": len(ws),
        "mlp_seconds": mlp_seconds,
        "uncalibrated": summarize(mean, ws.target, ws.slip, std_before),
        "calibrated": summarize(mean, ws.target, ws.slip, std_after),
        "calibrated_braking_range": summarize(
            mean[in_range], ws.target[in_range], ws.slip[in_range], std_after[in_range]
        )["all"],
        "by_slip": [
            {"low": lo, "high": hi, **summarize(mean[m], ws.target[m], ws.slip[m], std_after[m])["all"]}
            for lo, hi in zip(SLIP_BINS[:-1], SLIP_BINS[1:], strict=True)
            if (m := (ws.slip >= lo) & (ws.slip < hi)).any()
        ],
        "arrays": {"mean": mean, "var": var, "std_before": std_before, "std_after": std_after},
    }
    if baseline is not None:
        start = time.perf_counter()
        estimate = np.asarray(baseline(ws.x), dtype=float)
        out["baseline_seconds"] = time.perf_counter() - start
        finite = np.isfinite(estimate)
        out["baseline_finite_fraction"] = float(finite.mean())
        out["baseline"] = summarize(estimate[finite], ws.target[finite], ws.slip[finite])
        out["baseline_braking_range"] = summarize(
            estimate[finite & in_range], ws.target[finite & in_range], ws.slip[finite & in_range]
        )["all"]
        # The MLP on the same windows the baseline answered, so the two RMSEs compare like for like.
        out["mlp_on_baseline_windows"] = summarize(mean[finite], ws.target[finite], ws.slip[finite])
        out["arrays"]["baseline"] = estimate
    print(f"  {name}: {len(ws)} windows, MC {mlp_seconds:.1f} s")
    return out


def plot_wet(ws: WindowSet, result: dict, path: Path) -> None:
    """Estimate and sigma against window slip on the wet road (cf. the paper's Fig. 3a)."""
    order = np.argsort(ws.slip)
    slip, arrays = ws.slip[order], {k: v[order] for k, v in result["arrays"].items()}
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    top.fill_between(
        slip,
        arrays["mean"] - 2 * arrays["std_after"],
        arrays["mean"] + 2 * arrays["std_after"],
        color="tab:blue",
        alpha=0.25,
        label="MLP +-2 sigma (calibrated)",
    )
    top.plot(slip, arrays["mean"], ".", ms=2, color="tab:blue", label="MLP mean")
    if "baseline" in arrays:
        top.plot(slip, arrays["baseline"], ".", ms=2, color="tab:orange", alpha=0.5, label="baseline")
    top.axhline(float(ws.target[0]), color="k", lw=1, label="true lambda*")
    top.set_ylim(0.0, 0.35)
    top.set_ylabel("lambda* estimate")
    top.legend(loc="upper right", fontsize=8)
    bottom.semilogy(slip, np.sqrt(arrays["var"]), ".", ms=3, color="tab:green", label="MC-dropout std only")
    bottom.semilogy(slip, arrays["std_before"], ".", ms=1, color="tab:gray", label="sigma, eq. 12 (uncalibrated)")
    bottom.semilogy(slip, arrays["std_after"], ".", ms=2, color="tab:blue", label="sigma, calibrated")
    bottom.axvline(LOW_SLIP, color="k", ls=":", lw=1)
    bottom.set_xlabel("window mean slip lambda")
    bottom.set_ylabel("sigma")
    bottom.legend(loc="upper right", fontsize=8)
    fig.suptitle("wet asphalt (lambda* = 0.131): estimate and uncertainty vs slip")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_scatter(ws: WindowSet, result: dict, path: Path) -> None:
    """Estimate vs truth on the held-out curves, coloured by window slip."""
    fig, ax = plt.subplots(figsize=(6, 6))
    if "baseline" in result["arrays"]:
        ax.scatter(ws.target, result["arrays"]["baseline"], s=1, color="tab:orange", alpha=0.15, label="baseline")
    sc = ax.scatter(
        ws.target, result["arrays"]["mean"], c=ws.slip, s=3, cmap="viridis", vmin=0, vmax=float(ws.slip.max())
    )
    ax.legend(loc="upper left")
    lo, hi = float(ws.target.min()) - 0.03, float(ws.target.max()) + 0.03
    ax.plot([lo, hi], [lo, hi], "k-", lw=1)
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("true lambda*")
    ax.set_ylabel("estimate (MLP MC mean, coloured by window slip)")
    fig.colorbar(sc, label="window mean slip")
    ax.set_title("held-out curves: estimate vs truth")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_reliability(curves: dict[str, tuple[np.ndarray, np.ndarray]], path: Path) -> None:
    """Observed vs nominal coverage of central intervals."""
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    ax.plot([0, 1], [0, 1], "k-", lw=1, label="ideal")
    for label, (nominal, observed) in curves.items():
        ax.plot(nominal, observed, "o-", ms=3, label=label)
    ax.set_xlabel("nominal coverage")
    ax.set_ylabel("observed coverage")
    ax.set_title("reliability, held-out curves")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fmt(value: float | None, digits: int = 4) -> str:
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def write_report(path: Path, report: dict) -> None:
    """Markdown summary of ``report`` (the same numbers as metrics.json)."""
    lines = [
        "# Optimal-slip estimator evaluation",
        "",
        f"Artifact `{report['artifact']}` (training `{report['training']}`, dataset `{report['dataset']}`, "
        f"hash `{report['dataset_hash'][:12]}`). MC dropout S = {report['samples']}, every {report['stride']}-th "
        f"window. Baseline: {report['baseline']}.",
        "",
        f"Calibration (fitted on validation curves): uncalibrated Sigma = {report['sigma_before']:.3e} (scale 1), "
        f"calibrated Sigma = {report['sigma_after']:.3e}, MC-variance scale = {report['scale_after']:.3f}"
        + (
            "; variance scale per window-slip band "
            + ", ".join(f"{b:.2f}" for b in report["band_scales"])
            + f" (edges {list(report['slip_edges'])})."
            if report["band_scales"]
            else "."
        ),
        "",
        "## lambda* RMSE",
        "",
        f"Split by window mean slip at {LOW_SLIP}; braking range = window slip in {list(BRAKING_RANGE)}.",
        "",
        "| set | windows | MLP all | MLP < 0.08 | MLP >= 0.08 | MLP braking range | baseline all | baseline < 0.08 "
        "| baseline >= 0.08 | baseline braking range | MLP on baseline's windows |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, res in report["sets"].items():
        mlp = res["calibrated"]
        base = res.get("baseline")
        row = [
            name,
            str(res["windows"]),
            _fmt(mlp["all"]["rmse"]),
            _fmt(mlp["low_slip"]["rmse"]),
            _fmt(mlp["high_slip"]["rmse"]),
            _fmt(res["calibrated_braking_range"]["rmse"]),
        ]
        if base is None:
            row += ["n/a"] * 5
        else:
            row += [
                _fmt(base["all"]["rmse"]),
                _fmt(base["low_slip"]["rmse"]),
                _fmt(base["high_slip"]["rmse"]),
                _fmt(res["baseline_braking_range"]["rmse"]),
                _fmt(res["mlp_on_baseline_windows"]["all"]["rmse"]),
            ]
        lines.append("| " + " | ".join(row) + " |")
    lines += [
        "",
        "## Uncertainty (before -> after calibration)",
        "",
        "| set | part | NLL | 95% coverage | Spearman(sigma, abs err) | mean sigma |",
        "|---|---|---|---|---|---|",
    ]
    for name, res in report["sets"].items():
        for part in ("all", "low_slip", "high_slip"):
            b, a = res["uncalibrated"][part], res["calibrated"][part]
            if "nll" not in a:
                continue
            lines.append(
                f"| {name} | {part} | {_fmt(b['nll'], 3)} -> {_fmt(a['nll'], 3)} | {_fmt(b['coverage'], 3)} -> "
                f"{_fmt(a['coverage'], 3)} | {_fmt(b['spearman'], 3)} -> {_fmt(a['spearman'], 3)} | "
                f"{_fmt(b['mean_std'])} -> {_fmt(a['mean_std'])} |"
            )
    lines += [
        "",
        "## By window slip (calibrated; where to trust the estimate)",
        "",
        "| set | window slip | windows | RMSE | 95% coverage | mean sigma |",
        "|---|---|---|---|---|---|",
    ]
    for name, res in report["sets"].items():
        for row in res["by_slip"]:
            lines.append(
                f"| {name} | [{row['low']:.2f}, {min(row['high'], 1.0):.2f}) | {int(row['n'])} | {_fmt(row['rmse'])} | "
                f"{_fmt(row['coverage'], 3)} | {_fmt(row['mean_std'])} |"
            )
    lines += ["", "Mean sigma at window slip < 0.08 over mean sigma at >= 0.08 (the paper expects > 1):", ""]
    for name, res in report["sets"].items():
        lines.append(
            f"- {name}: {_fmt(res['uncalibrated']['std_ratio_low_high']['value'], 2)} (uncalibrated), "
            f"{_fmt(res['calibrated']['std_ratio_low_high']['value'], 2)} (calibrated)"
        )
    lines += [
        "",
        "## Plots",
        "",
        "- `wet_sigma_vs_slip.png`: estimate +-2 sigma and sigma vs window slip on wet asphalt (cf. paper Fig. 3a)",
        "- `scatter_test.png`: estimate vs truth on the held-out curves",
        "- `reliability.png`: observed vs nominal coverage before and after calibration",
        "",
    ]
    path.write_text("\n".join(lines))


def _json_ready(obj: object) -> object:
    if isinstance(obj, dict):
        return {k: _json_ready(v) for k, v in obj.items() if k != "arrays"}
    if isinstance(obj, float) and math.isnan(obj):
        return None
    return obj


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--artifact", type=Path, default=DEFAULT_ARTIFACT, help="model artifact")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "estimator_eval", help="report folder")
    parser.add_argument("--samples", type=int, default=500, help="MC-dropout passes S")
    parser.add_argument("--stride", type=int, default=10, help="use every k-th window of each set")
    parser.add_argument("--baseline", default=DEFAULT_BASELINE, help="module:function, or 'none'")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (the machine is shared)")
    parser.add_argument("--seed", type=int, default=7, help="seed of the dropout masks")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)

    artifact = load_artifact(args.artifact)
    config = DatasetConfig(**artifact.dataset)
    if config.settings_hash() != artifact.dataset_hash:
        raise SystemExit(
            f"{args.artifact}: dataset settings hash {artifact.dataset_hash[:12]} does not match this code's "
            f"{config.settings_hash()[:12]}; the held-out curves would not be the ones it was trained without"
        )
    baseline_name, baseline = resolve_baseline(args.baseline)
    print(
        f"artifact {args.artifact}: dataset {config.name}, training {artifact.training.get('name')}; "
        f"baseline: {baseline_name}"
    )

    # Windows of the other sampler on the same held-out curves show how the net does on windows it was not
    # trained on (e.g. the online estimator's wider windows for a paper-trained net).
    other_name = "braking" if config.sampler == "consecutive" else "paper"
    other = DatasetConfig(
        **{
            **vars(DATASET_CONFIGS[other_name]),
            **{
                k: getattr(config, k)
                for k in ("lam_star_min", "lam_star_max", "n_train", "n_val", "n_test", "spread", "window", "seed")
            },
        }
    )
    sets = {
        "test": build_split(config, "test").every(args.stride),
        **{f"road_{name}": road_windows(name, config).every(args.stride) for name in ("dry", "wet", "snow")},
        f"test_{other_name}_windows": build_split(other, "test").every(args.stride),
    }
    results = {
        name: evaluate_set(name, ws, artifact, args.samples, args.seed + k, baseline)
        for k, (name, ws) in enumerate(sets.items())
    }

    args.out.mkdir(parents=True, exist_ok=True)
    plot_wet(sets["road_wet"], results["road_wet"], args.out / "wet_sigma_vs_slip.png")
    plot_scatter(sets["test"], results["test"], args.out / "scatter_test.png")
    test_arrays = results["test"]["arrays"]
    curves = {
        "eq. 12 (uncalibrated)": reliability(test_arrays["mean"], test_arrays["std_before"], sets["test"].target),
        "calibrated": reliability(test_arrays["mean"], test_arrays["std_after"], sets["test"].target),
    }
    plot_reliability(curves, args.out / "reliability.png")

    report = {
        "artifact": str(args.artifact),
        "training": artifact.training.get("name"),
        "dataset": config.name,
        "dataset_hash": artifact.dataset_hash,
        "samples": args.samples,
        "stride": args.stride,
        "baseline": baseline_name,
        "sigma_before": artifact.uncalibrated.sigma_obs,
        "sigma_after": artifact.calibration.sigma_obs,
        "scale_after": artifact.calibration.mc_scale,
        "slip_edges": artifact.calibration.slip_edges,
        "band_scales": artifact.calibration.band_scales,
        "reliability_test": {k: {"nominal": v[0].tolist(), "observed": v[1].tolist()} for k, v in curves.items()},
        "sets": results,
    }
    write_report(args.out / "report.md", report)
    (args.out / "metrics.json").write_text(json.dumps(_json_ready(report), indent=1))
    print((args.out / "report.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
