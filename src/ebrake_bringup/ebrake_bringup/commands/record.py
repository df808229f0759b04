#!/usr/bin/env python3
"""Record ROS topics into a rosbag2 bag (what ``ros2 bag record`` does; rosbag2 is not installable here).

Usage::

    python scripts/record.py --out DIR [--topics /a /b:pkg/msg/Type ...] [--storage sqlite3|mcap]
                             [--commit-period S] [--scan-period S] [--take-period S] [--depth N] [--status-period S]
                             [--include-hidden] [--node-name NAME] [--ros-args ...]

Without ``--topics`` every topic that appears on the graph is recorded. Prints
``recording N topics: ...`` whenever topics are added, ``acknowledged N messages`` as messages
become durable, and ``stopped: ...`` at the end. SIGINT, SIGTERM or SIGHUP stop it cleanly (exit 0);
see docs/recording.md for what a kill leaves behind.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

import rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from ebrake_bringup.bag import STORAGES
from ebrake_bringup.interrupts import STOP_SIGNALS
from ebrake_bringup.recorder import Recorder
from ebrake_bringup.recorder_config import RecorderConfig, TopicSpec

_DEFAULTS = RecorderConfig(out=Path("."))


def parse_args(argv: list[str]) -> RecorderConfig:
    """Recorder configuration from the command line (ROS arguments removed)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="bag directory to create (must not exist)")
    parser.add_argument(
        "--topics", nargs="+", default=[], metavar="TOPIC", help="/name or /name:pkg/msg/Type; default: all topics"
    )
    parser.add_argument("--storage", choices=STORAGES, default=_DEFAULTS.storage, help="rosbag2 storage (sqlite3)")
    parser.add_argument("--commit-period", type=float, default=_DEFAULTS.commit_period, help="s between commits")
    parser.add_argument("--scan-period", type=float, default=_DEFAULTS.scan_period, help="s between graph scans")
    parser.add_argument(
        "--take-period", type=float, default=_DEFAULTS.take_period, help="s of sleep after a take that found messages"
    )
    parser.add_argument("--depth", type=int, default=_DEFAULTS.depth, help="subscription history depth")
    parser.add_argument(
        "--status-period", type=float, default=_DEFAULTS.status_period, help="min s between 'acknowledged' lines"
    )
    parser.add_argument("--include-hidden", action="store_true", help="also record hidden topics")
    parser.add_argument(
        "--latched", nargs="+", default=[], metavar="TOPIC", help="typed topics to subscribe transient-local"
    )
    parser.add_argument("--node-name", default=_DEFAULTS.node_name, help="name of the recorder node")
    args = parser.parse_args(remove_ros_args(argv)[1:])
    if args.out.exists() or args.out.is_symlink():
        parser.error(f"--out {args.out} exists; a recording never overwrites anything: choose a new path")
    if not args.out.parent.is_dir():
        parser.error(f"--out {args.out}: its folder {args.out.parent} does not exist")
    try:
        return RecorderConfig(
            out=args.out,
            topics=tuple(TopicSpec.parse(t) for t in args.topics),
            storage=args.storage,
            commit_period=args.commit_period,
            scan_period=args.scan_period,
            take_period=args.take_period,
            depth=args.depth,
            status_period=args.status_period,
            include_hidden=args.include_hidden,
            latched=tuple(args.latched),
            node_name=args.node_name,
        )
    except ValueError as exc:
        parser.error(str(exc))


def main(argv: list[str] | None = None) -> int:
    """Record until SIGINT, SIGTERM or SIGHUP; returns the exit status."""
    argv = sys.argv if argv is None else argv
    stop = threading.Event()
    # Our handlers only ask the loop to stop, so the bag is always closed by the normal path; a stop
    # that a parent held back during our imports (ebrake_bringup.processes) is delivered at the unblock.
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda *_: stop.set())
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    config = parse_args(argv)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    try:
        with Recorder(config) as recorder:
            recorder.run(stop)
    except (FileExistsError, RuntimeError) as exc:
        cause = f": {exc.__cause__}" if exc.__cause__ else ""
        print(f"record.py: {exc}{cause}", file=sys.stderr)
        return 1
    finally:
        # Python's finalization would reset our handlers to the default action: a late signal would kill.
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
