#!/usr/bin/env python3
"""Latency and throughput of the online estimator core: fast MC dropout vs naive torch, plus the per-sample parts.

Per-window latency of MC-dropout inference at S passes (default 500) on one
core, p50 and p99 over --calls calls, side by side with the naive torch
implementation (the SlipMLP in train mode on a batch of S copies of the
window), the two interleaved in blocks so both see the same machine load;
batch throughput (windows/s) of both; and the per-sample cost of the
reconstruction, the window and the RLS baseline. Prints a table and writes
JSON.

Uses the trained artifact (src/ebrake_estimator/models/slip_mlp.pt) when it
exists, else random weights of the paper architecture (latency does not
depend on the weight values, only a little on how many first-layer units are
active, which is reported). The kernel is the one ``mc_kernel.backend()``
picks (reported): ``EBRAKE_KERNEL=numpy`` times the numpy path.

Usage: python scripts/bench_estimator.py [--json out/bench_estimator.json] [--calls 10000] [--samples 500]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

TARGET_P99_US = 100.0
TARGET_SPEEDUP = 5.0
TARGET_THROUGHPUT = 5000.0
BLOCK = 200
"""Calls per block when interleaving the fast and naive measurements."""


def _pin_blas() -> str:
    """One BLAS thread for numpy; must run before numpy is imported, since OpenBLAS sizes its pool at load."""
    try:
        import threadpoolctl  # noqa: F401  (presence check; limits are applied after numpy loads)

        return "threadpoolctl"
    except ImportError:
        for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(name, "1")
        return f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']} (threadpoolctl not installed)"


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=Path("out/bench_estimator.json"), help="JSON output path")
    parser.add_argument("--calls", type=int, default=10_000, help="timed calls per latency figure (>= 1000)")
    parser.add_argument("--samples", type=int, default=500, help="MC-dropout passes S")
    parser.add_argument("--seed", type=int, default=0, help="seed of the windows, weights and masks")
    parser.add_argument("--artifact", type=Path, default=None, help="model artifact (default: the committed one)")
    args = parser.parse_args(argv)
    if args.calls < 1000:
        parser.error("--calls must be >= 1000 for a p99")
    blas = _pin_blas()

    # Imported here, after the BLAS pool size is set.
    import gc
    import resource
    import time

    import numpy as np
    import torch

    from ebrake_common.friction import ROADS
    from ebrake_estimator import mc_kernel
    from ebrake_estimator.artifact import DEFAULT_ARTIFACT, load_artifact
    from ebrake_estimator.baseline import baseline_estimate_windows
    from ebrake_estimator.mc_dropout import McDropoutConfig, McDropoutPredictor
    from ebrake_estimator.model import SlipMLP
    from ebrake_estimator.peak_evidence import PeakEvidence, PeakEvidenceParams
    from ebrake_estimator.reconstruction import WheelModel, WheelReconstructor
    from ebrake_estimator.rls import RlsTracker
    from ebrake_estimator.window import SlipWindow

    if blas == "threadpoolctl":
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
        blas = "threadpoolctl (1 thread)"
    torch.set_num_threads(1)

    artifact_path = args.artifact or DEFAULT_ARTIFACT
    if artifact_path.is_file():
        artifact = load_artifact(artifact_path)
        model, weights = artifact.model, f"trained artifact {artifact_path}"
        calibration = artifact.calibration
        config = McDropoutConfig(
            samples=args.samples,
            seed=args.seed,
            observation_variance=calibration.sigma_obs,
            variance_scale=calibration.mc_scale,
            slip_edges=calibration.slip_edges,
            band_scales=calibration.band_scales,
        )
    else:
        torch.manual_seed(args.seed)
        model, weights = SlipMLP(), "random weights, paper architecture (no trained artifact found)"
        config = McDropoutConfig(samples=args.samples, seed=args.seed)
    n_pairs = model.config.window

    # Realistic inputs: n pairs on a reference road over a random slip span, with reconstruction-like noise.
    rng = np.random.default_rng(args.seed)
    curves = list(ROADS.values())
    pool = np.empty((1024, 2 * n_pairs))
    for row in pool:
        low = rng.uniform(0.0, 0.3)
        slip = rng.uniform(low, low + rng.uniform(0.005, 0.2), n_pairs)
        row[0::2] = slip
        row[1::2] = curves[rng.integers(len(curves))].mu(slip) + rng.normal(0.0, 0.005, n_pairs)

    fast = McDropoutPredictor(model, config)
    model.train()
    s = args.samples

    def naive(window: torch.Tensor) -> tuple[float, float]:
        with torch.no_grad():
            out = model(window.expand(s, -1)).double()
            return float(out.mean()), float(out.var(unbiased=False))

    pool_t = torch.as_tensor(pool, dtype=torch.float32)
    with torch.no_grad():
        z = (pool_t - model.input_mean) / model.input_std
        active = float((model.body[1](model.body[0](z)) > 0).float().sum(1).mean())

    def timed(fn, inputs, count: int, out: list[int], clock=time.perf_counter_ns) -> None:
        for i in range(count):
            x = inputs[i % len(inputs)]
            start = clock()
            fn(x)
            out.append(clock() - start)

    for _ in range(3):  # warm-up: caches, allocator, torch's first-call paths
        timed(fast.predict, pool, 300, [])
        timed(naive, pool_t, 300, [])
    # Wall-clock latency is the figure of merit; the thread's CPU time, measured in a second pass, is the
    # same calls without the time other processes took the core away (a shared machine's p99 is mostly that).
    measured: dict[str, dict[str, list[int]]] = {"wall": {"fast": [], "naive": []}, "cpu": {"fast": [], "naive": []}}
    # Two suspects for a tail that the code could cause, counted over the fast blocks: minor page faults
    # (fresh memory on the hot path) and garbage collections (allocation of tracked objects).
    faults = collections = 0
    load_before = os.getloadavg()
    for kind, clock in (("wall", time.perf_counter_ns), ("cpu", time.thread_time_ns)):
        for block in range(0, args.calls, BLOCK):
            count = min(BLOCK, args.calls - block)
            faults -= resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
            collections -= sum(g["collections"] for g in gc.get_stats())
            timed(fast.predict, pool[block % 1024 :], count, measured[kind]["fast"], clock)
            faults += resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
            collections += sum(g["collections"] for g in gc.get_stats())
            timed(naive, pool_t[block % 1024 :], count, measured[kind]["naive"], clock)
    load_after = os.getloadavg()

    def pct(ns: list[int]) -> dict[str, float]:
        us = np.asarray(ns) / 1e3
        return {
            "min_us": float(us.min()),
            "p50_us": float(np.percentile(us, 50)),
            "p90_us": float(np.percentile(us, 90)),
            "p99_us": float(np.percentile(us, 99)),
            "mean_us": float(us.mean()),
            "calls": len(ns),
        }

    fast_stats, naive_stats = pct(measured["wall"]["fast"]), pct(measured["wall"]["naive"])
    fast_cpu, naive_cpu = pct(measured["cpu"]["fast"]), pct(measured["cpu"]["naive"])

    def throughput(run, windows, reps: int = 5) -> float:
        run(windows[:64])
        rates = []
        for _ in range(reps):
            start = time.perf_counter_ns()
            run(windows)
            rates.append(len(windows) / ((time.perf_counter_ns() - start) / 1e9))
        return float(np.median(rates))

    batch_windows = np.concatenate([pool] * 4)

    def naive_batch(windows: np.ndarray, chunk: int = 16) -> None:
        xt = torch.as_tensor(windows, dtype=torch.float32)
        with torch.no_grad():
            for lo in range(0, len(xt), chunk):
                part = xt[lo : lo + chunk]
                out = model(part.repeat_interleave(s, dim=0)).view(len(part), s).double()
                out.mean(1), out.var(1, unbiased=False)

    fast_rate = throughput(fast.predict_batch, batch_windows)
    naive_rate = throughput(naive_batch, batch_windows[:512], reps=3)

    # Per-sample parts of the estimator tick.
    def wheel_load(speed: float) -> float:
        return max(0.45 * (5000.0 * 9.81 - 3.0 * speed * speed), 0.0)

    recon = WheelReconstructor(WheelModel(wheel_radius=0.3, wheel_inertia=0.45, load=wheel_load))
    step = iter(range(10**9))

    def recon_update(_: object) -> None:
        k = next(step)
        recon.update(60.0 - 1e-3 * k, 170.0 - 3e-3 * k, 2000.0, 1e-3 * k)

    window = SlipWindow(n_pairs)
    out = np.empty(2 * n_pairs)
    for k in range(n_pairs):
        window.push((0.1, 0.5 + k * 1e-3))

    def window_tick(pair: tuple[float, float]) -> None:
        window.push(pair)
        window.array(out)

    def control(_: object) -> None:
        # Fixed pure-Python work of a few tens of us: its tail is the machine's (preemption), not the code's.
        total = 0.0
        for _ in range(1500):
            total += 1.0

    # The part of a window's time no vectorizing can shorten: the mask generator's serial raw draws.
    draws = np.empty(round(active + model.config.hidden * (model.config.layers - 1)) * s // 4, dtype=np.uint64)
    state = mc_kernel.seed_state(args.seed)

    # The tire evidence on a probe-like dither (slip 0.09 / 0.10, 80 ms halves): a full record at every update.
    evidence = PeakEvidence(PeakEvidenceParams())
    evidence_clock = [0]

    def evidence_push(_: object) -> None:
        t = 1e-3 * evidence_clock[0]
        evidence_clock[0] += 1
        slip = 0.10 if int(t / 0.08) % 2 else 0.09
        evidence.push(t, slip, 0.8 + slip)

    for _ in range(500):
        evidence_push(None)

    rls = RlsTracker()
    pairs = [(float(a), float(b)) for a, b in zip(pool[:, 0], pool[:, 1], strict=True)]
    parts: dict[str, dict[str, float]] = {}
    for name, fn, inputs in (
        (f"mask draws ({draws.size} raw SFC64)", lambda _: mc_kernel.fill_raw(state, draws), [None]),
        ("reconstruction update", recon_update, [None]),
        ("window push + array", window_tick, pairs),
        ("RLS update", lambda pair: rls.update(*pair), pairs),
        ("tire evidence push", evidence_push, [None]),
        ("tire evidence update (tick)", lambda _: evidence.update(1e-3 * evidence_clock[0], 0.095), [None]),
        ("RLS optimal_slip", lambda _: rls.optimal_slip(), [None]),
        ("LS window fit (1 window)", lambda x: baseline_estimate_windows(x[None, :]), pool),
        ("control: fixed Python loop", control, [None]),
    ):
        timed(fn, inputs, 500, [])
        ns: list[int] = []
        timed(fn, inputs, args.calls, ns)
        parts[name] = pct(ns)
    ls_rate = throughput(baseline_estimate_windows, batch_windows)

    accuracy = _accuracy(np, ROADS, WheelModel, WheelReconstructor, RlsTracker, baseline_estimate_windows)
    speedup = naive_stats["p99_us"] / fast_stats["p99_us"]
    report = {
        "weights": weights,
        "kernel": {"backend": mc_kernel.backend(), "library": str(mc_kernel.LIBRARY)},
        "samples": s,
        "mean_active_first_layer_units": active,
        "hidden": model.config.hidden,
        "fast": fast_stats,
        "naive_torch": naive_stats,
        "fast_cpu_time": fast_cpu,
        "naive_torch_cpu_time": naive_cpu,
        "p99_speedup": speedup,
        "fast_calls_page_faults": faults,
        "fast_calls_gc_collections": collections,
        "p50_speedup": naive_stats["p50_us"] / fast_stats["p50_us"],
        "batch_windows_per_s": {"fast": fast_rate, "naive_torch": naive_rate, "ls_baseline": ls_rate},
        "parts": parts,
        "accuracy": accuracy,
        "targets": {
            "p99_us_max": TARGET_P99_US,
            "p99_speedup_min": TARGET_SPEEDUP,
            "throughput_min": TARGET_THROUGHPUT,
        },
        "met": {
            "p99": fast_stats["p99_us"] <= TARGET_P99_US,
            "speedup": speedup >= TARGET_SPEEDUP,
            "throughput": fast_rate >= TARGET_THROUGHPUT,
        },
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "torch": torch.__version__,
            "torch_threads": torch.get_num_threads(),
            "blas_threads": blas,
            "loadavg_before": load_before,
            "loadavg_after": load_after,
        },
        "seed": args.seed,
    }

    print(f"weights: {weights}")
    print(f"kernel: {mc_kernel.backend()} ({mc_kernel.LIBRARY})")
    print(f"S = {s}, hidden = {model.config.hidden}, mean active first-layer units = {active:.1f}")
    print(f"threads: torch {torch.get_num_threads()}, BLAS {blas}")
    print(f"load average before/after: {load_before[0]:.2f} / {load_after[0]:.2f} on {os.cpu_count()} cores")
    print()
    columns = ("min", "p50", "p90", "p99", "mean")
    print(f"{'per window, S = ' + str(s) + ', wall [us]':34s}" + "".join(f"{c:>9s}" for c in columns))
    for name, stats_ in (("fast MC dropout (kernel)", fast_stats), ("naive torch (train, S copies)", naive_stats)):
        print(f"{name:34s}" + "".join(f"{stats_[c + '_us']:9.1f}" for c in columns))
    print(f"{'speedup naive / fast':34s}{'':9s}{report['p50_speedup']:9.1f}{'':9s}{speedup:9.1f}")
    print("thread CPU time of the same calls (excludes time the core was given to other processes):")
    for name, stats_ in (("fast MC dropout (kernel)", fast_cpu), ("naive torch (train, S copies)", naive_cpu)):
        print(f"{name:34s}" + "".join(f"{stats_[c + '_us']:9.1f}" for c in columns))
    print(f"during the {2 * args.calls} fast calls: {faults} minor page faults, {collections} garbage collections")
    print()
    print(f"{'batch throughput, S = ' + str(s):34s} {'windows/s':>10s}")
    for name, rate in (("fast MC dropout", fast_rate), ("naive torch", naive_rate), ("LS baseline (no MC)", ls_rate)):
        print(f"{name:34s} {rate:10.0f}")
    print()
    print(f"{'per sample / per tick':34s} {'p50 [us]':>10s} {'p99 [us]':>10s}")
    for name, stats_ in parts.items():
        print(f"{name:34s} {stats_['p50_us']:10.1f} {stats_['p99_us']:10.1f}")
    print()
    rec = accuracy["reconstruction"]
    print(f"reconstruction, closed-form dry run ({rec['run']}):")
    print(f"{'':34s} {'max|dslip|':>10s} {'max|dmu|':>10s} {'off-curve':>10s} {'rms':>9s}")
    for mode, row in rec["modes"].items():
        print(
            f"{mode:34s} {row['slip_max']:10.2e} {row['mu_max']:10.2e} {row['off_curve_max']:10.2e}"
            f" {row['off_curve_rms']:9.2e}"
        )
    print()
    print(f"{'LS baseline lambda* error':34s} {'lambda*':>8s} {'window':>8s} {'RLS':>8s} {'dense':>8s}")
    for road, row in accuracy["baseline"].items():
        print(
            f"{road:34s} {row['optimal_slip']:8.4f} {row['window_error']:+8.4f} {row['rls_error']:+8.4f}"
            f" {row['dense_error']:+8.4f}"
        )
    print()
    for key, ok in report["met"].items():
        print(f"target {key}: {'met' if ok else 'NOT met'}")

    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


def _accuracy(np, roads, wheel_model, reconstructor, rls_baseline, estimate_windows) -> dict:
    """Reconstruction error on a closed-form braking run and baseline lambda* error on the reference roads.

    The run: v = 60 - 2 t m/s, slip 0.15 + 0.1 sin(2 pi t) on the dry road for 5 s at 1 kHz, load
    0.45 (5000 g - 3 v^2) N, r = 0.3 m, J = 0.45 kg m^2, torque from J w' = r mu F_z - T_b; noisy variant
    with std 0.05 m/s, 0.05 rad/s and 20 N m (seed 3). Baseline: one window of 15 pairs evenly spread on
    [0, 0.5], RLS (0.999) after 5 s of a 2 Hz sweep over [0, 0.5] at 1 kHz, and the dense least-squares fit
    on [0, 0.5] (the regressor's own approximation limit). Exact friction throughout.
    """
    from ebrake_estimator.baseline import argmax_on_range, regressor
    from ebrake_estimator.reconstruction import ReconstructionConfig

    dry = roads["dry"]
    radius, inertia = 0.3, 0.45
    t = np.arange(0.0, 5.0, 1e-3)
    v = 60.0 - 2.0 * t
    slip = 0.15 + 0.1 * np.sin(2.0 * np.pi * t)
    slip_dot = 0.1 * 2.0 * np.pi * np.cos(2.0 * np.pi * t)
    w = v * (1.0 - slip) / radius
    w_dot = (-2.0 * (1.0 - slip) - v * slip_dot) / radius
    load = 0.45 * (5000.0 * 9.81 - 3.0 * v**2)
    mu = dry.mu(slip)
    torque = radius * load * mu - inertia * w_dot
    wheel = wheel_model(radius, inertia, load=lambda speed: max(0.45 * (5000.0 * 9.81 - 3.0 * speed**2), 0.0))
    rng = np.random.default_rng(3)
    noisy = (
        v + 0.05 * rng.standard_normal(t.size),
        w + 0.05 * rng.standard_normal(t.size),
        torque + 20.0 * rng.standard_normal(t.size),
    )
    modes = {}
    for name, filtered, signals in (
        ("matched low-pass (default)", True, (v, w, torque)),
        ("derivative only", False, (v, w, torque)),
        ("matched low-pass, noisy", True, noisy),
        ("derivative only, noisy", False, noisy),
    ):
        rec = reconstructor(wheel, ReconstructionConfig(filter_signals=filtered))
        pairs = [rec.update(a, b, c, d) for a, b, c, d in zip(*(x.tolist() for x in signals), t.tolist(), strict=True)]
        ok = np.array([p is not None for p in pairs])
        got = np.array([p for p in pairs if p is not None])
        off = got[:, 1] - dry.mu(got[:, 0])
        modes[name] = {
            "slip_max": float(np.max(np.abs(got[:, 0] - slip[ok]))),
            "mu_max": float(np.max(np.abs(got[:, 1] - mu[ok]))),
            "off_curve_max": float(np.max(np.abs(off))),
            "off_curve_rms": float(np.sqrt(np.mean(off**2))),
        }

    baseline = {}
    spread = np.linspace(0.0, 0.5, 15)
    sweep_t = np.arange(0.0, 5.0, 1e-3)
    sweep = 0.25 - 0.25 * np.cos(2.0 * np.pi * 2.0 * sweep_t)
    dense = np.linspace(0.0, 0.5, 5001)
    for name, curve in roads.items():
        window = np.empty(30)
        window[0::2], window[1::2] = spread, curve.mu(spread)
        rls = rls_baseline()
        for lam, f in zip(sweep.tolist(), curve.mu(sweep).tolist(), strict=True):
            rls.update(lam, f)
        theta = np.linalg.lstsq(regressor(dense), curve.mu(dense), rcond=None)[0]
        baseline[name] = {
            "optimal_slip": curve.optimal_slip,
            "window_error": float(estimate_windows(window[None, :])[0]) - curve.optimal_slip,
            "rls_error": rls.optimal_slip() - curve.optimal_slip,
            "dense_error": float(argmax_on_range(theta, 0.0, 0.5, 2001)) - curve.optimal_slip,
        }
    return {
        "reconstruction": {"run": "dry, slip 0.15 +- 0.1 at 1 Hz, v 60 -> 50 m/s, 1 kHz", "modes": modes},
        "baseline": baseline,
    }


if __name__ == "__main__":
    sys.exit(main())
