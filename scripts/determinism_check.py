"""Graph runs of one landing, some under competing CPU load, each against the in-process loop to the last bit.

Runs the landing (lockstep, 1 kHz, S = 500, ``--policy``, default mlp) ``--runs`` times through the graph without
the recorder, the last ``--loaded`` of them while ``--busy`` processes spin on the CPU, and compares every graph
stopping distance and stopping time with the in-process loop's (same seed, same machine: bit equality is meaningful
here). Prints one line per run and a JSON summary; exits 1 if any run differs or fails (a failed run is reported,
not compared).

Example::

    python scripts/determinism_check.py --scenario DSW --runs 20 --loaded 10
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ebrake_controller.setpoint import ESTIMATOR_KIND


def _busy(count: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="DSW", help="scenario name or YAML path")
    parser.add_argument("--seed", type=int, default=0, help="seed of noise and MC dropout, >= 0")
    parser.add_argument("--policy", default="mlp", choices=[p for p, kind in ESTIMATOR_KIND.items() if kind == "mlp"],
                        help="set-point policy (one that reads the MLP estimator)")  # fmt: skip
    parser.add_argument("--runs", type=int, default=20, help="graph runs, >= 1")
    parser.add_argument("--loaded", type=int, default=10, help="how many of them run under competing load")
    parser.add_argument("--busy", type=int, default=2, help="busy processes competing during a loaded run, >= 1")
    args = parser.parse_args(argv)
    if args.runs < 1 or not 0 <= args.loaded <= args.runs or args.busy < 1 or args.seed < 0:
        parser.error("need --runs >= 1, 0 <= --loaded <= --runs, --busy >= 1, --seed >= 0")

    from ebrake_bringup.closed_loop import run_closed_loop
    from ebrake_bringup.graph_run import GraphRunConfig, NodeFailedError
    from ebrake_bringup.orchestrator import run_graph
    from ebrake_common.aircraft import load_aircraft
    from ebrake_controller.parameters import load_controller_config
    from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor

    pipeline = EstimatorPipeline(load_predictor(), load_aircraft())
    local = run_closed_loop(args.scenario, load_controller_config(policy=args.policy), pipeline, seed=args.seed).landing
    reference = (local.stopping_distance, local.stopping_time)
    print(f"in-process: stopping distance {reference[0]!r} m, time {reference[1]!r} s", flush=True)
    rows = []
    for i in range(args.runs):
        loaded = i >= args.runs - args.loaded
        hogs = _busy(args.busy) if loaded else []
        try:
            with tempfile.TemporaryDirectory(prefix="determinism_") as out:
                started = time.monotonic()
                config = GraphRunConfig(
                    args.scenario,
                    Path(out),
                    seed=args.seed,
                    policy=args.policy,
                    record=False,
                    sim_params={"start_timeout": 120.0},  # start-up under load is slow; the roll is what is checked
                    startup_timeout=120.0,
                )
                run = run_graph(config)
                wall = time.monotonic() - started
        except NodeFailedError as exc:  # reported and counted: a run that did not end cleanly proves nothing either way
            rows.append({"run": i + 1, "loaded": loaded, "failed": str(exc).splitlines()[0]})
            print(json.dumps(rows[-1]), flush=True)
            continue
        finally:
            for hog in hogs:
                hog.kill()
                hog.wait()
        status = run.final_status
        got = (float(status.stopping_distance), float(status.stopping_time))  # both compared to the bit
        row = {
            "run": i + 1,
            "loaded": loaded,
            "stopping_distance_m": got[0],
            "stopping_time_s": got[1],
            "equal": got == reference,
            "missed_steps": int(status.missed_steps),
            "rtf": round(run.real_time_factor, 3),
            "wall_s": round(wall, 1),
            "load_average": round(os.getloadavg()[0], 2),
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    failed = [r for r in rows if "failed" in r]
    rows = [r for r in rows if "failed" not in r]
    summary = {
        "scenario": args.scenario,
        "seed": args.seed,
        "policy": args.policy,
        "in_process_stopping_distance_m": reference[0],
        "runs": len(rows),
        "loaded_runs": sum(r["loaded"] for r in rows),
        "busy_processes": args.busy,
        "equal": sum(r["equal"] for r in rows),
        "equal_loaded": sum(r["equal"] for r in rows if r["loaded"]),
        "failed_runs": len(failed),
        "rtf_min_max": [min(r["rtf"] for r in rows), max(r["rtf"] for r in rows)] if rows else None,
    }
    print(json.dumps(summary, indent=2))
    return 0 if summary["equal"] == summary["runs"] and not failed else 1


if __name__ == "__main__":
    sys.exit(main())
