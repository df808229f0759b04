#!/usr/bin/env python3
"""Run a campaign spec (YAML) on Dask distributed: every landing a task, one result row each.

    python scripts/campaign_dask.py scripts/campaigns/tiny.yaml                 # LocalCluster, 2 workers
    python scripts/campaign_dask.py scripts/campaigns/fleet_10k.yaml --workers 2
    python scripts/campaign_dask.py SPEC --scheduler tcp://host:8786            # an existing cluster
    python scripts/campaign_dask.py SPEC --only 3f2a9c                          # one landing by its key

The spec is validated whole before anything starts (an error names the field). Rows go to
``--out`` (default ``out/campaigns/<spec name>``): ``parts/`` as they finish, then
``results.parquet`` and ``results.csv`` (one row per landing and runner), ``summary.md`` and the
plots. Landings that already have a row are skipped, so a rerun resumes an interrupted campaign;
nothing written is ever deleted. Ctrl-C or SIGTERM stops cleanly, keeping every finished row.
See docs/campaign.md.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

DEFAULT_MODEL = ROOT / "src" / "ebrake_estimator" / "models" / "slip_estimator.npz"
"""The estimator the nodes run (ebrake_estimator.estimator_artifact.DEFAULT_ESTIMATOR, named here so that a wrong
argument is reported before numpy is imported)."""


def code_commit() -> str:
    """Git commit of this checkout, ``-dirty`` if tracked files differ from it; ``unknown`` outside git."""
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("-dirty" if dirty else "")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("spec", type=Path, help="campaign spec (YAML)")
    parser.add_argument("--out", type=Path, help="campaign folder (default out/campaigns/<spec name>)")
    parser.add_argument("--scheduler", help="address of an existing Dask scheduler (default: a LocalCluster)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="LocalCluster worker processes, one thread each (default: one per core)")  # fmt: skip
    parser.add_argument("--dashboard", default=":8787", help="LocalCluster dashboard address (:0 for any port)")
    parser.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="trained estimator artifact")
    parser.add_argument("--only", metavar="KEY", help="run only the landing whose key starts with KEY")
    parser.add_argument("--retry-failed", action="store_true", help="run landings with a failed row again")
    parser.add_argument("--dry-run", action="store_true", help="validate and count, run nothing")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if not args.model.is_file():
        parser.error(f"--model {str(args.model)!r} does not exist")
    return args


def _stop_on_sigterm(signum, frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    args = parse_args(argv)
    from ebrake_bringup.campaign.spec import SpecError, default_context, load_spec
    from ebrake_bringup.campaign.store import CampaignLockedError, ResultStore

    context = default_context(args.model)
    try:
        campaign = load_spec(args.spec, context)
    except (SpecError, FileNotFoundError) as exc:
        print(f"campaign_dask: {exc}", file=sys.stderr)
        return 2
    landings = campaign.landings
    if args.only:
        try:
            landings = (campaign.by_key(args.only),)
        except KeyError as exc:
            print(f"campaign_dask: {exc.args[0]}", file=sys.stderr)
            return 2
    graph = sum(x.graph for x in landings)
    print(f"campaign {campaign.name!r}: {len(landings)} landings ({graph} also through the ROS graph)", flush=True)
    if args.dry_run:
        return 0
    from ebrake_bringup.campaign.engine import pending, run_pending, start_client
    from ebrake_bringup.campaign.summary import write_summary

    out = args.out if args.out is not None else ROOT / "out" / "campaigns" / campaign.name
    store = ResultStore(out)
    try:
        store.lock()
    except CampaignLockedError as exc:
        print(f"campaign_dask: {exc}", file=sys.stderr)
        return 2
    selected = campaign if not args.only else campaign.__class__(campaign.name, landings, campaign.parameter_names,
                                                                  campaign.context)  # fmt: skip
    todo = pending(selected, store, retry_failed=args.retry_failed)
    print(f"{len(selected.landings) + graph - len(todo)} rows already in {out}; {len(todo)} to run", flush=True)
    signal.signal(signal.SIGTERM, _stop_on_sigterm)
    stats = None
    client = cluster = None
    try:
        if todo:
            started = time.perf_counter()
            client, cluster = start_client(args.scheduler, args.workers, args.dashboard)
            workers = len(client.scheduler_info()["workers"])
            print(f"Dask: {workers} worker(s) at {client.scheduler.address}, up in {time.perf_counter() - started:.1f}"
                  f" s; dashboard {client.dashboard_link}", flush=True)  # fmt: skip
            run_context = {**context, "model": str(args.model.resolve()), "code_commit": code_commit()}
            stats = run_pending(client, selected, store, todo, run_context, progress=not args.no_progress)
    except KeyboardInterrupt:
        print("campaign_dask: interrupted; every finished row is kept, rerun to resume", file=sys.stderr)
        return 130
    except RuntimeError as exc:
        print(f"campaign_dask: {exc}", file=sys.stderr)
        return 1
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
        rows = store.merge()
        store.unlock()
    write_summary(rows, campaign, out, stats)
    if stats is not None:
        info = {"ran": stats.submitted, "failed": stats.failed, "lost": stats.lost, "wall_s": round(stats.wall_s, 1),
                "landings_per_s": round(stats.submitted / stats.wall_s, 3) if stats.wall_s > 0 else None,
                "worker_peak_rss_mib": {w: round(b / 2**20) for w, b in stats.worker_peak_rss.items()}}  # fmt: skip
        print(json.dumps(info, indent=1))
        if stats.interrupted:
            print("campaign_dask: interrupted; every finished row is kept, rerun to resume", file=sys.stderr)
            return 130
    if args.only and rows:
        print(json.dumps([r for r in rows if r["key"] == landings[0].key], indent=1, default=str))
    print(f"wrote {out}/results.parquet, results.csv, summary.md and plots ({len(rows)} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
