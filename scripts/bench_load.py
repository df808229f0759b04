#!/usr/bin/env python3
"""Load test: the whole graph in wall-clock mode at 1 kHz for 60 s; deadline misses, latency, memory.

The simulator steps in real time (``mode: wall_clock``), the estimator runs the MLP with
S = 500 MC-dropout passes every 10 steps and the controller answers every step without waiting
(``lockstep: false``). The recorder is not run: on this 2-core machine it cannot write eight
topics at 1 kHz (the orchestrator then fails it for not acknowledging every step) and it would
take the CPU the test is about; a light probe process keeps only the step and the DDS source
and reception timestamps of ``/wheel_states``, ``/friction_estimate`` and ``/brake_command``. The roll is a
Dry runway with a light pilot demand (300 N m per wheel by default) so that it lasts the whole
60 s above the anti-skid cut-out speed and the estimator forms valid pairs (full MC-dropout
load) all along; ``max_time`` ends it.

Reported (printed as a table and written as JSON):

- the simulator's deadline misses (a step whose work ended after its period; the schedule then
  skips ahead, so each late step counts once, see ``ebrake_sim.skip_ahead.SkipAheadSchedule``),
  the schedule slip (sum of the overruns: how far sim time fell behind wall time) and the
  simulator's busy wall time per step (not sleeping), both from its final log line;
- commands: steps with none, and steps whose command was sent more than one period after the
  measurement (the simulator then applied the previous one);
- latency measurement -> command, p50 / p99 / max: the DDS source timestamp of ``/brake_command``
  step k (set by the controller's publish) minus that of ``/wheel_states`` step k (set by the
  simulator's), one system clock; the same for measurement -> estimate on the estimator's ticks,
  and measurement sent -> command received at the probe (what the simulator sees, plus one hop);
- resident memory (RSS, all processes of each node's process group) at the first status of the
  roll and at its end, and the largest sample (every 5 s wall).

Usage::

    python scripts/bench_load.py [--duration 60] [--rate 1000] [--samples 500] [--out out/bench_load]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from ebrake_bringup.graph_run import GraphRunConfig
from ebrake_bringup.orchestrator import run_graph
from ebrake_bringup.processes import NodeProcess

NODES = ("sim", "estimator", "controller", "load_probe")
PROBED = ("/wheel_states", "/friction_estimate", "/brake_command")
SAMPLE_EVERY_S = 5.0
PROBE_BATCH_S = 0.01
"""Sleep of the probe after each batch of messages, wall s (history depth 10000 holds 10 s at 1 kHz)."""


CLOCK_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def group_usage(pgid: int) -> tuple[int, float]:
    """Resident memory (KiB) and CPU time (s) of every process in process group ``pgid`` (0 when gone)."""
    rss, cpu = 0, 0.0
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[2]) != pgid:  # fields after the comm: state, ppid, pgrp, ..., utime (12), stime (13)
                continue
            cpu += (int(fields[11]) + int(fields[12])) * CLOCK_TICK_S
            for line in (stat.parent / "status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    rss += int(line.split()[1])
        except (OSError, IndexError, ValueError):
            continue
    return rss, cpu


class MemorySampler:
    """Graph hook: RSS and CPU time of each node at the first status, every ``SAMPLE_EVERY_S`` wall s, at the end."""

    def __init__(self) -> None:
        self.samples: dict[str, list[tuple[float, float, int, float]]] = {n: [] for n in NODES}
        self._next = 0.0

    def _sample(self, run) -> None:
        for name in NODES:
            try:
                proc = run.process(name)
            except KeyError:
                continue
            if proc.process is not None and proc.returncode is None:
                self.samples[name].append((time.monotonic(), run.sim_time, *group_usage(proc.process.pid)))

    def poll(self, run) -> None:
        if run.statuses and time.monotonic() >= self._next:
            self._next = time.monotonic() + SAMPLE_EVERY_S
            self._sample(run)

    def finish(self, run) -> None:
        self._sample(run)


def _percentiles(values: np.ndarray) -> dict[str, float]:
    if len(values) == 0:
        return {"n": 0}
    return {
        "n": len(values),
        "p50_ms": round(float(np.percentile(values, 50)) * 1e3, 3),
        "p99_ms": round(float(np.percentile(values, 99)) * 1e3, 3),
        "max_ms": round(float(np.max(values)) * 1e3, 3),
    }


def run_probe(out: Path) -> int:
    """The probe process: (step, source ns, received ns) of every probed message, saved to ``out`` at SIGINT.

    It waits on its subscriptions directly and takes each message with its DDS info (the
    mechanism of ``ebrake_common.ros.wait_set``): an executor turn per message would cost it a third of
    a core at this rate, taken from the nodes under test. After each wake-up it sleeps
    ``PROBE_BATCH_S`` so that it takes messages in batches instead of waking for every one: the
    stamps it keeps are set by DDS (source: at the publish; reception: by the transport's
    listener thread when the sample arrives), so batching delays none of them.
    """
    import signal

    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    from ebrake_msgs.msg import BrakeCommand, FrictionEstimate, WheelStates

    stop = []
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    node = rclpy.create_node("ebrake_load_probe")
    rows: dict[str, list[tuple[int, int, int]]] = {topic: [] for topic in PROBED}
    qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    subs = [
        node.create_subscription(cls, topic, lambda _: None, q)
        for topic, cls, q in zip(
            PROBED, (WheelStates, FrictionEstimate, BrakeCommand), (qos, latched, qos), strict=True
        )
    ]
    wait_set = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, node.context.handle)
    try:
        while not stop:
            wait_set.clear_entities()
            for sub in subs:
                wait_set.add_subscription(sub.handle)
            wait_set.wait(50_000_000)
            for topic, sub in zip(PROBED, subs, strict=True):
                append = rows[topic].append
                while (taken := sub.handle.take_message(sub.msg_type, False)) is not None:
                    msg, info = taken
                    append((msg.step, info["source_timestamp"], info["received_timestamp"]))
            time.sleep(PROBE_BATCH_S)
    finally:
        np.savez(out, **{topic.strip("/"): np.array(r, dtype=np.int64).reshape(-1, 3) for topic, r in rows.items()})
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


class ProbeHook:
    """Graph hook: starts the probe before the simulator."""

    def __init__(self, out: Path) -> None:
        self.out = out

    def before_sim(self, run) -> None:
        argv = [sys.executable, str(Path(__file__).resolve()), "--probe", str(self.out)]
        run.group.add(NodeProcess("load_probe", argv, dict(run.env), run.group.log_dir / "load_probe.log").start())


def analyse(probe: Path, rate_hz: float) -> dict:
    """Latencies and command coverage from the probe's timestamps."""
    data = np.load(probe)
    wheels, estimates, commands = (data[t.strip("/")] for t in PROBED)

    def first_by_step(rows: np.ndarray) -> dict[int, tuple[int, int]]:
        out: dict[int, tuple[int, int]] = {}
        for step, source, received in rows:
            out.setdefault(int(step), (int(source), int(received)))
        return out

    measured, estimated, commanded = first_by_step(wheels), first_by_step(estimates), first_by_step(commands)
    steps = sorted(measured)
    sent = np.array([(commanded[k][0] - measured[k][0]) * 1e-9 for k in steps if k in commanded])
    seen = np.array([(commanded[k][1] - measured[k][0]) * 1e-9 for k in steps if k in commanded])
    ticks = np.array([(estimated[k][0] - measured[k][0]) * 1e-9 for k in sorted(estimated) if k in measured])
    period = 1.0 / rate_hz
    return {
        "measured_steps": len(steps),
        "steps_without_command": sum(1 for k in steps if k not in commanded),
        "commands_sent_later_than_one_period": int(np.sum(sent > period)),
        "latency_measurement_to_command_sent": _percentiles(sent),
        "latency_measurement_to_command_received": _percentiles(seen),
        "latency_measurement_to_estimate_sent": _percentiles(ticks),
    }


SIM_SUMMARY = re.compile(r"(\d+) us/step busy in the sim;.* schedule slip ([0-9.]+) s")
"""The simulator's final log line: wall time per step not spent sleeping or waiting, and the schedule slip."""


def sim_summary(log: Path) -> dict[str, float]:
    """Busy time per step (us) and schedule slip (s) from the simulator's log; empty if the line is not there."""
    match = SIM_SUMMARY.search(log.read_text(errors="replace")) if log.exists() else None
    if match is None:
        return {}
    return {"sim_busy_us_per_step": int(match[1]), "schedule_slip_s": float(match[2])}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="sim (= wall) seconds of the roll")
    parser.add_argument("--rate", type=float, default=1000.0, help="plant step rate, Hz")
    parser.add_argument("--samples", type=int, default=500, help="MC-dropout passes S")
    parser.add_argument("--pilot-torque", type=float, default=300.0, help="pilot demand per wheel, N m")
    parser.add_argument("--out", type=Path, default=Path("out/bench_load"), help="folder (replaced)")
    parser.add_argument("--probe", type=Path, help=argparse.SUPPRESS)  # internal: run as the probe process
    args = parser.parse_args(argv)
    if args.probe is not None:
        return run_probe(args.probe)
    if args.out.exists():
        shutil.rmtree(args.out)
    memory = MemorySampler()
    probe = args.out / "probe.npz"
    config = GraphRunConfig(
        scenario="Dry",
        out_dir=args.out,
        policy="mlp",
        mode="wall_clock",
        sim_params={"max_time": args.duration, "rate_hz": args.rate},
        estimator_params={"samples": args.samples},
        controller_params={"lockstep": False, "pilot.torque": args.pilot_torque},
        timeout=args.duration * 3 + 120,
        record=False,
        hooks=(memory, ProbeHook(probe)),
    )
    started = time.monotonic()
    run = run_graph(config)
    status = run.final_status
    figures = {
        "rate_hz": args.rate,
        "samples": args.samples,
        "sim_time_s": round(run.sim_time, 3),
        "wall_time_s": round(run.wall_time, 3),
        "real_time_factor": round(run.real_time_factor, 4),
        "steps": int(status.step),
        "deadline_misses": int(status.deadline_misses),
        "deadline_miss_percent": round(100 * int(status.deadline_misses) / max(int(status.step), 1), 3),
        "end_reason": str(status.reason),
        **sim_summary(args.out / "logs" / "sim.log"),
    }
    figures.update(analyse(probe, args.rate))
    rss = {}
    for name, samples in memory.samples.items():
        if samples:
            values = [kib for _, _, kib, _ in samples]
            wall = samples[-1][0] - samples[0][0]
            rss[name] = {
                "cpu_percent_of_one_core": round(100 * (samples[-1][3] - samples[0][3]) / wall, 1) if wall else None,
                "start_MiB": round(values[0] / 1024, 1),
                "end_MiB": round(values[-1] / 1024, 1),
                "max_MiB": round(max(values) / 1024, 1),
                "growth_MiB": round((values[-1] - values[0]) / 1024, 1),
                "samples": len(values),
                "series_MiB": [round(kib / 1024, 1) for kib in values],
            }
    figures["nodes"] = rss
    figures["load_average_at_end"] = os.getloadavg()
    figures["bench_wall_s"] = round(time.monotonic() - started, 1)
    (args.out / "bench_load.json").write_text(json.dumps(figures, indent=2))
    print(json.dumps(figures, indent=2))
    print(f"written: {args.out / 'bench_load.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
