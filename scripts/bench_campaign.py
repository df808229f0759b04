#!/usr/bin/env python3
"""Figures of the Dask campaign engine (docs/campaign.md): throughput, scaling, overhead, and the serial check.

    python scripts/bench_campaign.py scaling --landings 40          # 1 then 2 workers, same landings
    python scripts/bench_campaign.py ceiling --landings 40          # the same without Dask: the machine's own
    python scripts/bench_campaign.py serial-check out/serial/results.json out/campaigns/table_i_serial

``scaling`` runs the same landings (Dry, oracle, one seed each; all of a like cost) on a fresh
LocalCluster of 1 and then of 2 workers, each into a new folder under ``--out``, and prints per
worker count: landings/s, the landings' own CPU and wall time, the engine overhead (worker-seconds
not spent inside a landing, over the landings' wall) and the load average around the run (the
machine is shared: CPU time per landing is the figure that does not depend on the load).

``ceiling`` is the control for ``scaling``: the same landings, each process running its share in a
loop with no engine at all (1 process, then 2 started together), and the same for a pure-Python spin
of fixed work; its efficiency from 1 to 2 processes is what this machine allows any engine.

``serial-check`` compares every run of ``scripts/campaign.py``'s results.json with the Dask
campaign's row of the same scenario, policy and seed, on every metric, for exact equality.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _scaling(args: argparse.Namespace) -> int:
    from ebrake_bringup.campaign.engine import pending, run_pending, start_client
    from ebrake_bringup.campaign.spec import default_context, parse_spec
    from ebrake_bringup.campaign.store import ResultStore
    from ebrake_estimator.estimator_artifact import DEFAULT_ESTIMATOR as DEFAULT_ARTIFACT

    context = default_context(DEFAULT_ARTIFACT)
    doc = {"scenarios": [args.scenario], "policies": ["oracle"], "seeds": {"start": 0, "count": args.landings}}
    campaign = parse_spec(doc, ROOT, context, name="bench")
    run_context = {**context, "model": str(DEFAULT_ARTIFACT), "code_commit": "bench"}
    stamp = time.strftime("%Y%m%dT%H%M%S")
    figures = {"landings": args.landings, "scenario": args.scenario, "cores": os.cpu_count(), "runs": [],
               "dashboard": not args.no_dashboard}  # fmt: skip
    for workers in args.workers:
        load_before = os.getloadavg()
        started = time.perf_counter()
        client, cluster = start_client(None, workers, dashboard=None if args.no_dashboard else ":0")
        up = time.perf_counter() - started
        try:
            store = ResultStore(args.out / f"{stamp}-w{workers}")
            stats = run_pending(client, campaign, store, pending(campaign, store), run_context, progress=False)
        finally:
            client.close()
            cluster.close()
        rows = store.rows()
        n = len(rows)
        worker_s = workers * stats.wall_s
        run = {
            "workers": workers,
            "cluster_start_s": round(up, 2),
            "wall_s": round(stats.wall_s, 2),
            "landings_per_s": round(n / stats.wall_s, 4),
            "cpu_s_per_landing": round(stats.task_cpu_s / n, 4),
            "task_wall_s_per_landing": round(stats.task_wall_s / n, 4),
            "engine_overhead": round((worker_s - stats.task_wall_s) / stats.task_wall_s, 4),
            "failed": stats.failed,
            "worker_peak_rss_mib": sorted(round(b / 2**20) for b in stats.worker_peak_rss.values()),
            "load_before": [round(x, 2) for x in load_before],
            "load_after": [round(x, 2) for x in os.getloadavg()],
        }
        figures["runs"].append(run)
        print(json.dumps(run), flush=True)
    by = {r["workers"]: r for r in figures["runs"]}
    if 1 in by and 2 in by:
        figures["scaling_efficiency_1_to_2"] = round(by[2]["landings_per_s"] / (2 * by[1]["landings_per_s"]), 4)
        figures["cpu_scaling_efficiency_1_to_2"] = round(
            by[2]["landings_per_s"]
            * by[2]["cpu_s_per_landing"]
            / (2 * by[1]["landings_per_s"] * by[1]["cpu_s_per_landing"]),
            4,
        )
        print(f"scaling efficiency 1 -> 2 workers: {100 * figures['scaling_efficiency_1_to_2']:.1f} %")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"scaling-{stamp}.json"
    path.write_text(json.dumps(figures, indent=1))
    print(f"wrote {path}")
    return 0


SPIN_ITERATIONS = 20_000_000
"""Work of one unit of the pure-Python control, a loop of additions (about a second here)."""


def _ceiling_share(task: tuple[str, str, list[int]]) -> tuple[float, float, float]:
    """Run one process's share (landings of ``scenario`` for the seeds, or spins); its (start, end, CPU s)."""
    kind, scenario, seeds = task
    if kind == "landing":
        from ebrake_bringup.closed_loop import run_closed_loop
        from ebrake_common.aircraft import load_aircraft
        from ebrake_controller.parameters import load_controller_config
        from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor

        pipeline, config = EstimatorPipeline(load_predictor(), load_aircraft()), load_controller_config(policy="oracle")
    start, cpu = time.perf_counter(), time.process_time()
    for seed in seeds:
        if kind == "landing":
            run_closed_loop(scenario, config, pipeline, seed=seed)
        else:
            total = 0
            for i in range(SPIN_ITERATIONS):
                total += i
    return start, time.perf_counter(), time.process_time() - cpu


def _ceiling(args: argparse.Namespace) -> int:
    import multiprocessing

    figures: dict = {"landings": args.landings, "scenario": args.scenario, "cores": os.cpu_count()}
    ctx = multiprocessing.get_context("spawn")
    for kind, units in (("landing", args.landings), ("spin", args.spins)):
        rates = {}
        for processes in (1, 2):
            shares = [list(range(units))[i::processes] for i in range(processes)]
            with ctx.Pool(processes) as pool:
                # Each process has imported and loaded everything before its clock starts; the rate is over
                # the span from the first share's start to the last one's end.
                spans = pool.map(_ceiling_share, [(kind, args.scenario, share) for share in shares])
            wall = max(end for _, end, _ in spans) - min(start for start, _, _ in spans)
            rates[processes] = units / wall
            figures[f"{kind}_{processes}_per_s"] = round(rates[processes], 4)
            figures[f"{kind}_{processes}_cpu_s_per_unit"] = round(sum(c for _, _, c in spans) / units, 4)
        figures[f"{kind}_efficiency_1_to_2"] = round(rates[2] / (2 * rates[1]), 4)
        print(f"{kind}: {rates[1]:.3f}/s with 1 process, {rates[2]:.3f}/s with 2: efficiency "
              f"{100 * figures[f'{kind}_efficiency_1_to_2']:.1f} %", flush=True)  # fmt: skip
    figures["load_after"] = [round(x, 2) for x in os.getloadavg()]
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"ceiling-{time.strftime('%Y%m%dT%H%M%S')}.json"
    path.write_text(json.dumps(figures, indent=1))
    print(f"wrote {path}")
    return 0


def _same(a: object, b: object) -> bool:
    """Equality of a results.json value and a row value (null is NaN there, infinities are strings)."""
    if a is None:
        return isinstance(b, float) and math.isnan(b)
    if a in ("inf", "-inf"):
        return b == float(a)
    return a == b


def _serial_check(args: argparse.Namespace) -> int:
    import pyarrow.parquet as pq

    serial = json.loads(Path(args.serial).read_text())["runs"]
    rows = pq.read_table(Path(args.dask) / "results.parquet").to_pylist()
    dask = {
        (r["scenario"], r["policy"], r["seed"]): r for r in rows if r["runner"] == "in_process" and r["status"] == "ok"
    }
    compared = equal = 0
    missing, different = [], []
    for run in serial:
        row = dask.get((run["scenario"], run["policy"], run["seed"]))
        if row is None:
            missing.append((run["scenario"], run["policy"], run["seed"]))
            continue
        compared += 1
        bad = [k for k, v in run["metrics"].items() if not _same(v, row[k])]
        equal += not bad
        if bad:
            different.append({"run": (run["scenario"], run["policy"], run["seed"]), "metrics": bad})
    print(json.dumps({"serial_runs": len(serial), "compared": compared, "equal_on_every_metric": equal,
                      "missing_in_dask": len(missing), "different": different[:10]}, indent=1))  # fmt: skip
    return 0 if compared and equal == compared and not missing else 1


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    scaling = sub.add_parser("scaling", help="landings/s with 1 and 2 workers, overhead")
    scaling.add_argument("--landings", type=int, default=40, help="landings per worker count")
    scaling.add_argument("--scenario", default="Dry", help="runway of every landing")
    scaling.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="worker counts to measure")
    scaling.add_argument("--out", type=Path, default=ROOT / "out" / "bench_campaign", help="folder of the runs")
    scaling.add_argument("--no-dashboard", action="store_true", help="LocalCluster without its dashboard server")
    ceiling = sub.add_parser("ceiling", help="the same landings in 1 and 2 plain processes, no engine")
    ceiling.add_argument("--landings", type=int, default=40, help="landings per process count")
    ceiling.add_argument("--spins", type=int, default=20, help="units of the pure-Python control per count")
    ceiling.add_argument("--scenario", default="Dry", help="runway of every landing")
    ceiling.add_argument("--out", type=Path, default=ROOT / "out" / "bench_campaign", help="folder of the figures")
    check = sub.add_parser("serial-check", help="Dask rows against scripts/campaign.py's results.json")
    check.add_argument("serial", type=Path, help="results.json of scripts/campaign.py")
    check.add_argument("dask", type=Path, help="campaign folder of scripts/campaign_dask.py")
    args = parser.parse_args(argv)
    if args.command == "scaling":
        if args.landings < 1 or any(w < 1 for w in args.workers):
            parser.error("--landings and --workers must be >= 1")
        return _scaling(args)
    if args.command == "ceiling":
        if args.landings < 2 or args.spins < 2:
            parser.error("--landings and --spins must be >= 2 (two processes share them)")
        return _ceiling(args)
    for path in (args.serial, args.dask / "results.parquet"):
        if not path.is_file():
            parser.error(f"{path} does not exist")
    return _serial_check(args)


if __name__ == "__main__":
    sys.exit(main())
