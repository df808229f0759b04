#!/usr/bin/env python3
"""Benchmark the plant simulator: in-process real-time factor and the node's lockstep steps/s.

    . scripts/bootstrap.sh && python scripts/bench_sim.py            # both figures
    python scripts/bench_sim.py --skip-node                           # in-process only (no ROS needed)

1. In-process: full landings at 1 kHz (truth and noisy sensors) with two trivial torque
   laws, a slip PI at lambda = 0.1 (what an anti-skid does: near the friction peak, no
   sub-steps) and a constant 3 kN m (low slip on dry: stiff, sub-stepped); real-time
   factor RTF = simulated s / wall s and / CPU s (process time, which a shared machine's
   other load disturbs less), best and median of ``--repeats`` (default 15), one process,
   one core, with the load average at the start.
2. Node: ``sim_node`` as a separate process in lockstep against a trivial controller in
   this process that answers each step with a constant torque as soon as its wheel
   states arrive; steps/s over the roll, as seen by the controller. Twice: the controller
   spinning a standard rclpy executor, then waiting on its subscription with an rcl wait
   set as the sim does (what the sim alone allows).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from ebrake_common.aircraft import load_aircraft
from ebrake_sim.landing import LandingConfig, simulate_landing
from ebrake_sim.laws import ConstantTorque, SlipPI


def bench_in_process(scenario: str, repeats: int) -> None:
    aircraft = load_aircraft()
    laws = {
        "slip PI 0.1": lambda: SlipPI(0.1, aircraft.wheel_radius, kp=2.0e4, ki=2.0e5, max_torque=8000.0),
        "constant 3 kN m": lambda: ConstantTorque(3000.0),
    }
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"in-process, scenario {scenario}, 1 kHz, {repeats} repeats, load average {load}:")
    print("  RTF = sim s / wall s and / CPU s, best (median)")
    for noise in (False, True):
        config = LandingConfig(sensor_noise=noise)
        for label, make in laws.items():
            wall, cpu = [], []
            for _ in range(repeats):
                start, start_cpu = time.perf_counter(), time.process_time()
                result = simulate_landing(scenario, aircraft, make(), config, seed=1)
                wall.append(time.perf_counter() - start)
                cpu.append(time.process_time() - start_cpu)
            sim = result.time[-1]
            print(
                f"  {label:16s} noise {'on ' if noise else 'off'}: {len(result):5d} steps, {sim:5.2f} s sim,"
                f" RTF wall {sim / min(wall):4.0f} ({sim / statistics.median(wall):4.0f}),"
                f" CPU {sim / min(cpu):4.0f} ({sim / statistics.median(cpu):4.0f});"
                f" {min(cpu) / len(result) * 1e6:5.2f} us/step; stop {result.stopping_distance:5.1f} m"
            )


def bench_node(max_time: float, rate_hz: float, fast_controller: bool) -> None:
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from ebrake_bringup.domain import apply_to_current_process, reserve_domain_id
    from ebrake_bringup.processes import start_node
    from ebrake_msgs.msg import BrakeCommand, GroundSpeed, SimStatus, WheelStates

    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    with reserve_domain_id() as lease:
        apply_to_current_process(lease)
        rclpy.init()
        node = rclpy.create_node("bench_controller")
        command = BrakeCommand(torque=[3000.0, 3000.0])
        publisher = node.create_publisher(BrakeCommand, "/brake_command", qos)
        marks: list[float] = []
        statuses: list[SimStatus] = []

        def answer(msg: WheelStates) -> None:
            command.step = msg.step
            publisher.publish(command)
            marks.append(time.perf_counter())

        wheels = node.create_subscription(WheelStates, "/wheel_states", answer, qos)
        node.create_subscription(GroundSpeed, "/ground_speed", lambda msg: None, qos)
        node.create_subscription(SimStatus, "/sim_status", statuses.append, qos)
        sim = start_node(
            "ebrake_sim",
            "sim_node",
            lease.env(),
            node_name="sim",
            params={"scenario": "Dry", "rate_hz": rate_hz, "max_time": max_time, "lockstep_timeout": 2.0},
            use_sim_time=False,
        )
        wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
        try:
            deadline = time.monotonic() + 120.0
            while not (statuses and statuses[-1].state != SimStatus.STATE_RUNNING):
                if time.monotonic() > deadline or sim.returncode not in (None, 0):
                    raise RuntimeError("sim node did not finish")
                if fast_controller and marks:
                    # The sim's own technique: wait on the one subscription, take, answer.
                    wait_set.clear_entities()
                    wait_set.add_subscription(wheels.handle)
                    wait_set.wait(10_000_000)
                    taken = wheels.handle.take_message(wheels.msg_type, wheels.raw)
                    if taken is None:  # idle: the roll may have ended, let the executor read the status
                        rclpy.spin_once(node, timeout_sec=0.0)
                    while taken is not None:
                        answer(taken[0])
                        taken = wheels.handle.take_message(wheels.msg_type, wheels.raw)
                else:
                    rclpy.spin_once(node, timeout_sec=0.1)
            sim.wait(timeout=10.0)
        finally:
            sim.stop()
            node.destroy_node()
            rclpy.try_shutdown()
    steps = len(marks) - 1
    rate = steps / (marks[-1] - marks[0])
    kind = "rcl wait set" if fast_controller else "rclpy executor"
    print(
        f"node, lockstep, {rate_hz:g} Hz, trivial controller ({kind}) in another process: {steps} steps,"
        f" {rate:.0f} steps/s ({rate / rate_hz:.2f}x real time), missed {statuses[-1].missed_steps}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="Dry")
    parser.add_argument("--repeats", type=int, default=15, help="in-process runs per roll (best and median)")
    parser.add_argument("--node-max-time", type=float, default=5.0, help="sim seconds of the node run")
    parser.add_argument("--skip-node", action="store_true")
    args = parser.parse_args()
    bench_in_process(args.scenario, args.repeats)
    if not args.skip_node:
        for fast in (False, True):
            bench_node(args.node_max_time, 1000.0, fast)


if __name__ == "__main__":
    main()
