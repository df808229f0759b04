"""Run one closed-loop landing through the ROS graph and write its report.

Every node is a separate process over DDS in a private ROS domain: simulator, estimator,
controller and recorder. Ctrl-C or a failing node stops all of them; the exit status is
non-zero and the message names the node.

Example::

    python scripts/run_landing.py --scenario DSW --policy mlp --actuator fast --out out/landing
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from ebrake_sim.actuator import load_actuator
from ebrake_sim.actuator_presets import ACTUATOR_PRESETS, actuator_label
from ebrake_sim.plant import LandingConfig
from ebrake_sim.runway import load_scenario
from ebrake_tools.bag_result import result_from_bag
from ebrake_tools.orchestrator import MODES, POLICIES, GraphRunConfig, NodeFailedError, run_graph
from ebrake_tools.report import strict_json, write_report


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="DSW", help="scenario name (e.g. DSW) or YAML path")
    parser.add_argument("--policy", default="mlp", choices=POLICIES, help="controller set-point policy")
    parser.add_argument(
        "--actuator",
        default="",
        choices=["", *ACTUATOR_PRESETS],
        help="brake actuator preset; default: the scenario file's, else the aircraft file's",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of sensor noise and MC dropout (>= 0)")
    parser.add_argument("--mode", default="lockstep", choices=MODES)
    parser.add_argument("--out", type=Path, default=Path("out/landing"), help="report folder (replaced)")
    parser.add_argument("--no-record", action="store_true", help="no bag: print the run's figures, no report")
    parser.add_argument("--timeout", type=float, default=600.0, help="wall-clock bound of the run, s")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
    except (ValueError, FileNotFoundError) as exc:
        print(f"run_landing: --scenario: {exc}", file=sys.stderr)
        return 2
    actuator = args.actuator or scenario.actuator or actuator_label(load_actuator())
    if args.out.exists():
        shutil.rmtree(args.out)
    config = GraphRunConfig(
        scenario=args.scenario,
        out_dir=args.out,
        policy=args.policy,
        actuator=args.actuator,
        seed=args.seed,
        mode=args.mode,
        timeout=args.timeout,
        record=not args.no_record,
    )
    started = time.monotonic()
    try:
        run = run_graph(config)
    except NodeFailedError as exc:
        print(f"run_landing: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("run_landing: interrupted; every node was stopped", file=sys.stderr)
        return 130
    status = run.final_status
    info = {
        "mode": args.mode,
        "wall_time_s": round(run.wall_time, 3),
        "sim_time_s": round(run.sim_time, 3),
        "real_time_factor": round(run.real_time_factor, 3),
        "missed_steps": int(status.missed_steps) if status else None,
        "rejected_commands": int(status.rejected_commands) if status else None,
        "deadline_misses": int(status.deadline_misses) if status else None,
        "total_wall_time_s": round(time.monotonic() - started, 1),
    }
    if run.bag is None:
        print(json.dumps({"scenario": args.scenario, "policy": args.policy, "actuator": actuator, **info}, indent=2))
        return 0
    stop_speed = float(config.sim_params.get("stop_speed", LandingConfig().stop_speed))
    result = result_from_bag(run.bag, args.policy, args.scenario, args.seed, actuator, stop_speed)
    metrics = write_report(result, args.out, info)
    print(json.dumps({"scenario": args.scenario, "policy": args.policy, "actuator": actuator,
                      **strict_json(metrics.as_dict()), **info}, indent=2))  # fmt: skip
    print(f"report: {args.out / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
