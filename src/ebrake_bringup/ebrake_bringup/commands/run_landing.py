"""Run one closed-loop landing through the ROS graph and write its report.

Every node is a separate process over DDS in a private ROS domain: simulator, estimator,
controller and recorder. A failing node stops all of them; the exit status is 1 and the
message names the node. SIGINT (Ctrl-C, once or twice), SIGTERM or SIGHUP stop every node
before the command exits with status 130; the ROS domain stays reserved until the last node is gone.

Results are never destroyed. Without ``--out`` each run writes a fresh folder
``out/landing/<UTC time>/`` and points the link ``out/landing/latest`` at it. ``--out DIR``
must be a new or empty folder; ``--overwrite`` lets a run reuse a folder of an earlier run
(only that run's own files, listed in ``RUN_FILES``, are replaced; anything else stays).
Every argument is checked before anything starts: a wrong one is one line on stderr and
exit status 2.

Example::

    python scripts/run_landing.py --scenario DSW --policy mlp --actuator fast
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from ebrake_bringup.cli import OneLineParser, seed
from ebrake_bringup.interrupts import EXIT_INTERRUPTED, Interrupted, StopOnSignals
from ebrake_common.actuator import load_actuator
from ebrake_controller.setpoint import POLICIES
from ebrake_sim.actuator_presets import ACTUATOR_PRESETS, actuator_label
from ebrake_sim.runway import load_scenario

MODES = ("lockstep", "wall_clock")
"""The simulator's modes (``ebrake_sim.sim_node.MODES``; that module loads rclpy, too slow for checking arguments)."""
LANDING_ROOT = Path("out/landing")
"""Where runs without ``--out`` go, one folder each."""
LATEST = "latest"
"""Name of the link in ``LANDING_ROOT`` to the newest run."""
RUN_FILES = ("bag", "logs", "report.md", "metrics.json", "estimate.png", "slip_friction.png", "speed_distance.png")
"""What a run writes into its folder: the only entries ``--overwrite`` replaces."""


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:  # also False for NaN
        raise argparse.ArgumentTypeError(f"must be > 0 s, got {text}")
    return value


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Parse and check every argument (scenario file, out folder included); exits with status 2 on a wrong one."""
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="DSW", help="scenario name (e.g. DSW) or YAML path")
    parser.add_argument("--policy", default="mlp", choices=POLICIES, help="controller set-point policy")
    parser.add_argument(
        "--actuator",
        default="",
        choices=["", *ACTUATOR_PRESETS],
        help="brake actuator preset; default: the scenario file's, else the aircraft file's",
    )
    parser.add_argument("--seed", type=seed, default=0, help="seed of sensor noise and MC dropout (>= 0)")
    parser.add_argument("--mode", default="lockstep", choices=MODES)
    parser.add_argument(
        "--out", type=Path, default=None, help=f"report folder, new or empty (default: {LANDING_ROOT}/<UTC time>)"
    )
    parser.add_argument("--overwrite", action="store_true", help="reuse --out of an earlier run (its files replaced)")
    parser.add_argument("--no-record", action="store_true", help="no bag: print the run's figures, no report")
    parser.add_argument("--timeout", type=_positive, default=600.0, help="wall-clock bound of the run, s")
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
    except (ValueError, FileNotFoundError, OSError) as exc:
        parser.error(f"--scenario: {exc}")
    args.actuator_label = args.actuator or scenario.actuator or actuator_label(load_actuator())
    if args.out is not None:
        problem = _out_problem(args.out, args.overwrite)
        if problem:
            parser.error(f"--out {args.out}: {problem}")
    return args


def _out_problem(out: Path, overwrite: bool) -> str | None:
    """Why ``out`` cannot take a run's results (None if it can)."""
    if out.exists() and not out.is_dir():
        return "exists and is not a folder"
    if out.is_dir():
        entries = sorted(p.name for p in out.iterdir())
        if entries and not overwrite:
            shown = ", ".join(entries[:5]) + (", ..." if len(entries) > 5 else "")
            return f"is not empty ({shown}); choose a new folder, or pass --overwrite to replace an earlier run's files"
        if not os.access(out, os.W_OK | os.X_OK):
            return "is not writable"
        return None
    parent = next((p for p in out.absolute().parents if p.exists()), None)
    if parent is None or not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot be created ({parent} is not a writable folder)"
    return None


def prepare_out(out: Path | None, overwrite: bool, now: datetime | None = None) -> Path:
    """Create the run's folder and return it; never deletes anything but an earlier run's ``RUN_FILES`` on overwrite.

    Without ``out``: ``LANDING_ROOT/<UTC time>`` (suffixed if taken); ``LANDING_ROOT/latest`` then links to it.

    Raises
    ------
    OSError
        If the folder cannot be created.
    """
    if out is None:
        stamp = (now or datetime.now(UTC)).strftime("%Y%m%dT%H%M%SZ")
        out = LANDING_ROOT / stamp
        suffix = 1
        while out.exists():
            suffix += 1
            out = LANDING_ROOT / f"{stamp}-{suffix}"
        out.mkdir(parents=True)
        link = LANDING_ROOT / LATEST
        if link.is_symlink() or not link.exists():
            # Replaced atomically: a reader never sees it missing.
            tmp = LANDING_ROOT / f".{LATEST}.{os.getpid()}"
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(out.name)
            os.replace(tmp, link)
        return out
    out.mkdir(parents=True, exist_ok=True)
    if overwrite:
        for name in RUN_FILES:
            path = out / name
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            elif path.exists() or path.is_symlink():
                path.unlink()
    return out


def main(argv: list[str] | None = None) -> int:
    with StopOnSignals() as stop:
        try:
            stop.raise_pending()
            return _run(parse_args(argv))
        except Interrupted as exc:
            print(f"run_landing: interrupted ({exc}); every node was stopped", file=sys.stderr)
            return EXIT_INTERRUPTED


def _run(args: argparse.Namespace) -> int:
    try:
        out = prepare_out(args.out, args.overwrite)
    except OSError as exc:
        print(f"run_landing: --out: {exc}", file=sys.stderr)
        return 2
    # Imported once the arguments are known to be good: these load rclpy, torch and matplotlib (seconds).
    from ebrake_bringup.graph_run import GraphRunConfig, NodeFailedError
    from ebrake_bringup.orchestrator import run_graph

    config = GraphRunConfig(
        scenario=args.scenario,
        out_dir=out,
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
        _report_failed_run(args, out, exc)
        return 1
    actuator = args.actuator_label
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
        "missing_from_bag": "; ".join(str(loss) for loss in run.missing.values()) or "none",
        # System-wide monotonic clock: a caller that noted it when starting this command gets the start-up time.
        "first_step_monotonic_s": run.first_step_at,
    }
    if run.bag is None:
        print(json.dumps({"scenario": args.scenario, "policy": args.policy, "actuator": actuator, **info}, indent=2))
        return 0
    from ebrake_bringup.bag_result import result_from_bag
    from ebrake_bringup.report import strict_json, write_report
    from ebrake_sim.plant import LandingConfig

    stop_speed = float(config.sim_params.get("stop_speed", LandingConfig().stop_speed))
    missing = [str(loss) for loss in run.missing.values()]
    try:
        result = result_from_bag(run.bag, args.policy, args.scenario, args.seed, actuator, stop_speed)
    except ValueError as exc:
        if not missing:
            raise
        # A loss the report cannot be built around (one per-step topic lacks steps another holds): said, not hidden.
        print(f"run_landing: no report: the bag misses {'; '.join(missing)} ({exc})", file=sys.stderr)
        return 1
    metrics = write_report(result, out, info, missing=missing)
    print(json.dumps({"scenario": args.scenario, "policy": args.policy, "actuator": actuator,
                      **strict_json(metrics.as_dict()), **info}, indent=2))  # fmt: skip
    print(f"report: {out / 'report.md'}")
    if missing:
        print("run_landing: the bag does not hold the whole roll (report.md says what it lacks)", file=sys.stderr)
    return 0


def _report_failed_run(args: argparse.Namespace, out: Path, failure: Exception) -> None:
    """Write the report of what a failed run recorded, saying that it failed; a bag that cannot be read is said."""
    bag = out / "bag"
    if args.no_record or not bag.is_dir():
        return
    from ebrake_bringup.bag import acknowledged_counts

    if not acknowledged_counts(bag).get("/ground_truth", 0):
        print("run_landing: no report: the failed run recorded no plant step", file=sys.stderr)
        return
    from ebrake_bringup.bag_result import result_from_bag
    from ebrake_bringup.report import write_report

    try:
        result = result_from_bag(bag, args.policy, args.scenario, args.seed, args.actuator_label)
        write_report(result, out, {"mode": args.mode, "failed": str(failure).splitlines()[0]})
    except Exception as exc:
        print(f"run_landing: no report: the bag of the failed run could not be read ({exc})", file=sys.stderr)
        return
    print(f"report of the failed run (what was recorded): {out / 'report.md'}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
