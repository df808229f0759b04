#!/usr/bin/env python3
"""Print a topic's messages as YAML, the way ``ros2 topic echo`` does (ros2cli is not installable here).

Usage::

    python scripts/echo.py /topic [--once | --count N] [--field a.b] [--full-length | --truncate-length N]
                           [--timeout S] [--bag DIR] [--ros-args ...]

Live, it waits for the topic to be published, takes its type from the graph, subscribes with a
QoS that matches every publisher (reliable and transient-local where all publishers are) and
runs on wall-clock time (it is a viewer: ``use_sim_time`` stays false). With ``--bag DIR`` it
prints the topic's messages from a recorded bag instead, and needs no ROS at all.
The output format is described in :mod:`ebrake_bringup.msg_yaml`.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, TextIO

from ebrake_bringup.bag import bag_topics, iter_messages
from ebrake_bringup.msg_yaml import DEFAULT_TRUNCATE_LENGTH, echo_text, get_field

ECHO_DEPTH = 100
"""History depth of the echo subscription, messages: a slow terminal should not cost messages."""


class _Printer:
    """Prints messages (or a field of them) until ``limit`` have been printed."""

    def __init__(self, args: argparse.Namespace, out: TextIO) -> None:
        self.field = args.field
        self.truncate = None if args.full_length else args.truncate_length
        self.limit = 1 if args.once else args.count
        self.out = out
        self.printed = 0

    @property
    def done(self) -> bool:
        return self.limit is not None and self.printed >= self.limit

    def __call__(self, msg: Any) -> None:
        if self.done:  # messages already taken when the limit was reached
            return
        value = get_field(msg, self.field) if self.field else msg
        self.out.write(echo_text(value, self.truncate))
        self.out.flush()
        self.printed += 1


def parse_args(argv: list[str]) -> argparse.Namespace:
    """Command line (ROS arguments already removed)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("topic", help="topic to echo, e.g. /wheel_states")
    parser.add_argument("--bag", type=Path, help="echo from this recorded bag instead of the live graph")
    limit = parser.add_mutually_exclusive_group()
    limit.add_argument("--once", action="store_true", help="print the first message, then exit")
    limit.add_argument("--count", type=int, metavar="N", help="print N messages, then exit")
    parser.add_argument("--field", help="print only this (dotted) field, e.g. header.stamp")
    parser.add_argument("--full-length", "-f", action="store_true", help="do not truncate strings and arrays")
    parser.add_argument(
        "--truncate-length",
        "-l",
        type=int,
        default=DEFAULT_TRUNCATE_LENGTH,
        help=f"truncate strings and arrays longer than this (default {DEFAULT_TRUNCATE_LENGTH})",
    )
    parser.add_argument("--timeout", type=float, help="live: give up after this many wall seconds, s")
    args = parser.parse_args(argv)
    if args.count is not None and args.count < 1:
        parser.error(f"--count must be >= 1, got {args.count}")
    if args.truncate_length < 0:
        parser.error(f"--truncate-length must be >= 0, got {args.truncate_length}")
    if args.timeout is not None and not args.timeout > 0:
        parser.error(f"--timeout must be > 0 s, got {args.timeout}")
    return args


def echo_bag(args: argparse.Namespace, out: TextIO) -> int:
    """Print the topic's messages from ``args.bag``; returns the exit status."""
    types = bag_topics(args.bag)
    if args.topic not in types:
        print(f"echo.py: {args.topic} is not in {args.bag}; it holds {', '.join(sorted(types))}", file=sys.stderr)
        return 1
    printer = _Printer(args, out)
    for _, _, msg in iter_messages(args.bag, [args.topic]):
        printer(msg)
        if printer.done:
            break
    return 0


def echo_live(args: argparse.Namespace, out: TextIO, ros_argv: list[str]) -> int:
    """Print the topic's messages from the graph; returns the exit status."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.signals import SignalHandlerOptions

    from ebrake_bringup.recorder import message_class, subscription_qos

    stop = threading.Event()
    rclpy.init(args=ros_argv, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    deadline = time.monotonic() + (args.timeout or math.inf)
    try:
        node = rclpy.create_node(f"ebrake_echo_{os.getpid()}", start_parameter_services=False)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        topic = expand_topic_name(args.topic, node.get_name(), node.get_namespace())
        types: list[str] = []
        while not (types and node.count_publishers(topic)):
            if stop.is_set() or time.monotonic() > deadline:
                print(f"echo.py: {topic} is not published", file=sys.stderr)
                return 1
            executor.spin_once(timeout_sec=0.1)
            types = dict(node.get_topic_names_and_types()).get(topic, [])
        if len(types) > 1:
            print(f"echo.py: cannot echo {topic}, it carries more than one type: {', '.join(types)}", file=sys.stderr)
            return 1
        cls = message_class(types[0])
        if args.field:
            get_field(cls(), args.field)  # a wrong field fails now, not at the first message
        printer = _Printer(args, out)
        qos = subscription_qos(node.get_publishers_info_by_topic(topic), ECHO_DEPTH)
        node.create_subscription(cls, topic, printer, qos)
        while not (stop.is_set() or printer.done or time.monotonic() > deadline):
            executor.spin_once(timeout_sec=0.1)
        return 0
    finally:
        rclpy.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    """Run the echo; returns the exit status."""
    argv = sys.argv if argv is None else argv
    # Only live mode needs ROS; keep --bag usable where rclpy is absent.
    own = argv[1 : argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    args = parse_args(own)
    try:
        return echo_bag(args, sys.stdout) if args.bag else echo_live(args, sys.stdout, argv)
    except (ValueError, ImportError, FileNotFoundError) as exc:
        print(f"echo.py: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
