#!/usr/bin/env python3
"""Recording throughput: how many messages per second record.py takes without losing one.

Usage::

    python scripts/bench_recorder.py [--rates 1000 2000 4000] [--duration 5] [--storage sqlite3]
                                     [--repeats N] [--take-period S ...] [--compare OTHER/scripts/record.py]

For each rate a publisher process sends the five measurement/estimate/command topics of the
graph (GroundSpeed, WheelStates, GroundTruth, FrictionEstimate, BrakeCommand) at that rate
each, for ``--duration`` wall seconds, to a recorder process (``scripts/record.py``) in a domain
of its own. Prints, per rate: messages published and recorded, the recorder's CPU load from the
first publish to the last acknowledgement (100 % = one core), and how long after the last
publish the last message was acknowledged (drain).
A rate is sustained when nothing is lost and the drain stays short (a commit period, plus up
to about a second when DDS has to repair a lost sample at the end of the stream).

``--take-period`` runs this checkout's recorder once with each given take period (s);
``--compare`` runs another ``record.py`` (say, a ``git worktree`` of the previous commit)
interleaved with this checkout's, run by run, so that both see the same machine load; the
summary gives, per recorder and rate, the lossless runs, the CPU load's best and median and
the recorder thread's wake-ups per second (voluntary context switches).
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

from ebrake_bringup.bag import acknowledged_counts, read_bag
from ebrake_bringup.domain import reserve_domain_id
from ebrake_bringup.processes import NodeProcess, wait_until
from ebrake_bringup.recorder import RECORD_SCRIPT, recorder_process

TOPICS = {
    "/ground_speed": "GroundSpeed",
    "/wheel_states": "WheelStates",
    "/ground_truth": "GroundTruth",
    "/friction_estimate": "FrictionEstimate",
    "/brake_command": "BrakeCommand",
}
SPECS = [f"{name}:ebrake_msgs/msg/{t}" for name, t in TOPICS.items()]
"""Typed, so the recorder subscribes before the publisher, which waits for it."""

PUBLISHER = """
import sys, time, rclpy
import ebrake_msgs.msg as m
from rclpy.qos import QoSProfile, ReliabilityPolicy
topics = {topics!r}
rate, duration = {rate!r}, {duration!r}
rclpy.init()
node = rclpy.create_node("bench_publisher")
qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
pubs = [(node.create_publisher(getattr(m, t), name, qos), getattr(m, t)()) for name, t in topics.items()]
while any(p.get_subscription_count() == 0 for p, _ in pubs):
    rclpy.spin_once(node, timeout_sec=0.02)
print("publishing", flush=True)
n = int(rate * duration)
start = time.monotonic()
for k in range(n):
    time.sleep(max(0.0, start + k / rate - time.monotonic()))
    for pub, msg in pubs:
        msg.step = k
        pub.publish(msg)
print(f"published {{n}} per topic in {{time.monotonic() - start:.3f}} s at", time.time_ns(), flush=True)
rclpy.spin(node)
"""


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _wakeups(pid: int) -> int:
    """Voluntary context switches of the process's main thread (the recording thread): its wake-ups."""
    status = Path(f"/proc/{pid}/status").read_text()
    return int(re.search(r"^voluntary_ctxt_switches:\s+(\d+)", status, re.M).group(1))


ACK_TIMEOUT = 15.0
"""Wall seconds to wait for the last acknowledgement after the last publish, s; a lossy run gives up then."""


def bench(
    rate: float, duration: float, storage: str, workdir: Path, script: Path = RECORD_SCRIPT, **options: object
) -> dict[str, float]:
    """One rate: publish, record with ``script`` (and ``RecorderConfig`` ``options``), stop; returns the figures."""
    out = Path(tempfile.mkdtemp(dir=workdir)) / f"bag_{int(rate)}_{storage}"
    with reserve_domain_id() as lease:
        env = lease.env()
        recorder = recorder_process(
            out, env, topics=SPECS, log_path=workdir / "recorder.log", script=script, storage=storage, **options
        )
        code = PUBLISHER.format(topics=TOPICS, rate=rate, duration=duration)
        publisher = NodeProcess("publisher", [sys.executable, "-c", code], env, workdir / "publisher.log")
        try:
            recorder.start()
            assert wait_until(lambda: "recording 5 topics" in recorder.log_path.read_text(), 30), recorder.log_tail()
            publisher.start()
            assert wait_until(lambda: "publishing" in publisher.log_path.read_text(), 60, 0.005), publisher.log_tail()
            pid = recorder.process.pid
            cpu0, wake0, t0 = _cpu_seconds(pid), _wakeups(pid), time.monotonic()
            published = wait_until(lambda: "published" in publisher.log_path.read_text(), duration + 60)
            assert published, publisher.log_tail()
            done_ns = int(re.search(r" at (\d+)", publisher.log_path.read_text()).group(1))
            expected = int(rate * duration)
            if storage == "sqlite3":
                acked = lambda: all(v >= expected for v in acknowledged_counts(out).values())  # noqa: E731
                wait_until(acked, ACK_TIMEOUT, period=0.01)
            else:
                wait_until(lambda: f"written {5 * expected} " in recorder.log_path.read_text(), ACK_TIMEOUT, 0.01)
            drain = (time.time_ns() - done_ns) * 1e-9
            elapsed = time.monotonic() - t0
            cpu, wakeups = (_cpu_seconds(pid) - cpu0) / elapsed, (_wakeups(pid) - wake0) / elapsed
        finally:
            publisher.stop()
            recorder.stop()
    counts = read_bag(out).counts
    return {
        "rate_per_topic_hz": rate,
        "published": 5 * expected,
        "recorded": sum(counts.values()),
        "msgs_per_s": 5 * rate,
        "recorder_cpu": cpu,
        "wakeups_per_s": wakeups,
        "drain_s": drain,
    }


def _line(label: str, r: dict[str, float]) -> str:
    return (
        f"{label:>8} {r['rate_per_topic_hz']:9.0f} {r['msgs_per_s']:7.0f} {r['published']:9d} {r['recorded']:9d}"
        f" {r['published'] - r['recorded']:6d} {100 * r['recorder_cpu']:7.0f}% {r['wakeups_per_s']:8.0f}"
        f" {r['drain_s']:8.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rates", type=float, nargs="+", default=[1000.0, 2000.0, 4000.0], help="Hz per topic")
    parser.add_argument("--duration", type=float, default=5.0, help="publishing time per rate, s")
    parser.add_argument("--storage", choices=("sqlite3", "mcap"), default="sqlite3")
    parser.add_argument("--repeats", type=int, default=1, help="runs per rate (and recorder)")
    parser.add_argument("--compare", type=Path, help="another record.py, run interleaved with this checkout's")
    parser.add_argument(
        "--take-period", type=float, nargs="+", default=[], metavar="S", help="run this checkout's recorder with each"
    )
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    if args.compare is not None and not args.compare.is_file():
        parser.error(f"--compare must name a record.py file, got {args.compare}")
    variants: dict[str, tuple[Path, dict[str, object]]] = {"this": (RECORD_SCRIPT, {})}
    if args.take_period:
        variants = {f"take{t * 1000:g}ms": (RECORD_SCRIPT, {"take_period": t}) for t in args.take_period}
    if args.compare:
        variants["compare"] = (args.compare.resolve(), {})
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    heads = ("recorder", "Hz/topic", "msgs/s", "published", "recorded", "lost", "rec CPU", "wakeup/s", "drain s")
    print(" ".join(f"{h:>{w}}" for h, w in zip(heads, (8, 9, 7, 9, 9, 6, 8, 8, 8), strict=True)))
    results: dict[tuple[str, float], list[dict[str, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rate in args.rates:
            for _ in range(args.repeats):
                for label, (script, options) in variants.items():
                    r = bench(rate, args.duration, args.storage, Path(tmp), script, **options)
                    results.setdefault((label, rate), []).append(r)
                    print(_line(label, r), flush=True)
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    heads = ("recorder", "Hz/topic", "msgs/s", "lossless", "CPU best", "CPU median", "wakeup/s med", "drain median")
    print("\n" + " ".join(f"{h:>{w}}" for h, w in zip(heads, (8, 9, 7, 9, 9, 11, 12, 13), strict=True)))
    for (label, rate), runs in results.items():
        cpu = [100 * r["recorder_cpu"] for r in runs]
        lossless = sum(r["recorded"] == r["published"] for r in runs)
        print(
            f"{label:>8} {rate:9.0f} {5 * rate:7.0f} {f'{lossless}/{len(runs)}':>9} {min(cpu):8.0f}%"
            f" {statistics.median(cpu):10.0f}% {statistics.median(r['wakeups_per_s'] for r in runs):12.0f}"
            f" {statistics.median(r['drain_s'] for r in runs):13.2f}"
        )


if __name__ == "__main__":
    main()
