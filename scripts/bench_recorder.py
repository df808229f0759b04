#!/usr/bin/env python3
"""Recording throughput: how many messages per second record.py takes without losing one.

Usage::

    python scripts/bench_recorder.py [--rates 1000 2000 4000] [--duration 5] [--storage sqlite3]

For each rate a publisher process sends the five measurement/estimate/command topics of the
graph (GroundSpeed, WheelStates, GroundTruth, FrictionEstimate, BrakeCommand) at that rate
each, for ``--duration`` wall seconds, to a recorder process (``scripts/record.py``) in a domain
of its own. Prints, per rate: messages published and recorded, the recorder's CPU load from the
first publish to the last acknowledgement (100 % = one core), and how long after the last
publish the last message was acknowledged (drain).
A rate is sustained when nothing is lost and the drain stays short (a commit period, plus up
to about a second when DDS has to repair a lost sample at the end of the stream).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from pathlib import Path

from ebrake_tools.bag import acknowledged_counts, read_bag
from ebrake_tools.domain import reserve_domain_id
from ebrake_tools.processes import NodeProcess, wait_until
from ebrake_tools.recorder import recorder_process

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


def bench(rate: float, duration: float, storage: str, workdir: Path) -> dict[str, float]:
    """One rate: publish, record, stop; returns the figures."""
    out = Path(tempfile.mkdtemp(dir=workdir)) / f"bag_{int(rate)}_{storage}"
    with reserve_domain_id() as lease:
        env = lease.env()
        recorder = recorder_process(out, env, topics=SPECS, log_path=workdir / "recorder.log", storage=storage)
        code = PUBLISHER.format(topics=TOPICS, rate=rate, duration=duration)
        publisher = NodeProcess("publisher", [sys.executable, "-c", code], env, workdir / "publisher.log")
        try:
            recorder.start()
            assert wait_until(lambda: "recording 5 topics" in recorder.log_path.read_text(), 30), recorder.log_tail()
            publisher.start()
            assert wait_until(lambda: "publishing" in publisher.log_path.read_text(), 60, 0.005), publisher.log_tail()
            cpu0, t0 = _cpu_seconds(recorder.process.pid), time.monotonic()
            published = wait_until(lambda: "published" in publisher.log_path.read_text(), duration + 60)
            assert published, publisher.log_tail()
            done_ns = int(re.search(r" at (\d+)", publisher.log_path.read_text()).group(1))
            expected = int(rate * duration)
            if storage == "sqlite3":
                wait_until(lambda: all(v >= expected for v in acknowledged_counts(out).values()), 60, period=0.01)
            else:
                wait_until(lambda: f"written {5 * expected} " in recorder.log_path.read_text(), 60, period=0.01)
            drain = (time.time_ns() - done_ns) * 1e-9
            cpu = (_cpu_seconds(recorder.process.pid) - cpu0) / (time.monotonic() - t0)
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
        "drain_s": drain,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rates", type=float, nargs="+", default=[1000.0, 2000.0, 4000.0], help="Hz per topic")
    parser.add_argument("--duration", type=float, default=5.0, help="publishing time per rate, s")
    parser.add_argument("--storage", choices=("sqlite3", "mcap"), default="sqlite3")
    args = parser.parse_args()
    print(f"{'Hz/topic':>9} {'msgs/s':>7} {'published':>9} {'recorded':>9} {'lost':>5} {'rec CPU':>8} {'drain s':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        for rate in args.rates:
            r = bench(rate, args.duration, args.storage, Path(tmp))
            print(
                f"{r['rate_per_topic_hz']:9.0f} {r['msgs_per_s']:7.0f} {r['published']:9d} {r['recorded']:9d}"
                f" {r['published'] - r['recorded']:5d} {100 * r['recorder_cpu']:7.0f}% {r['drain_s']:8.2f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
