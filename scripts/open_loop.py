#!/usr/bin/env python3
"""The paper's open-loop experiment (section IV-A, Fig. 3) through the real simulator and estimator nodes.

A feed-forward sinusoidal brake torque with constant bias, amplitude and frequency is
applied to both wheels on the wet runway (lambda* = 0.131). The torque drives the slip
from about 0.01 past the peak of the friction curve into lock-up and back in every cycle,
so the estimator sees (slip, friction) pairs from the whole curve. The simulator and the
estimator run as separate node processes in a private ROS domain, next to the recorder;
this script's own node is the open-loop brake: it answers each lockstep step k of the
simulator with the sinusoid's torque at t_k. Afterwards the bag is read back and the
estimates are compared with the ground truth, split by the mean slip of each estimate's
window (below / at or above 0.08, the paper's low-slip region).

Writes into ``--out``: ``bag/``, ``logs/``, ``fig3a_slip_friction.png`` (the pairs the
estimator reconstructed over the true curve, coloured by normalized sigma; slip over
time), ``fig3b_estimate.png`` (lambda*_hat against lambda* and the normalized sigma over
time), ``metrics.json`` and ``report.md``.

Example::

    python scripts/open_loop.py --out out/open_loop --seed 0
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import time
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ebrake_bringup.bag import acknowledged_counts, read_bag
from ebrake_bringup.domain import apply_to_current_process, reserve_domain_id
from ebrake_bringup.graph import wait_for_publishers, wait_for_subscribers
from ebrake_bringup.graph_run import NodeFailedError
from ebrake_bringup.open_loop import OpenLoopConfig, OpenLoopRun, analyse, write_report
from ebrake_bringup.orchestrator import graph_recorder
from ebrake_bringup.processes import NodeGroup, wait_until
from ebrake_common.ros.wait_set import SubscriptionWaiter
from ebrake_msgs.msg import BrakeCommand, FrictionEstimate, GroundSpeed, SimStatus, WheelStates
from ebrake_sim.sinusoid_brake import SinusoidBrake

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
"""The simulator's depth and reliability: lockstep needs every step's message."""
ESTIMATE_QOS = QoSProfile(
    depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
"""The estimator's latched profile (this reader needs only the newest tick, so not its writer's depth)."""
LISTENERS = 3
"""Subscribers of /wheel_states and /ground_speed the simulator waits for: estimator, recorder, this script."""
COMMAND_READERS = 2
"""Readers of /brake_command: the simulator and the recorder."""
SIM_TOPIC_READERS = "/sim_status=2,/ground_truth=1"
"""Readers the simulator waits for on its other topics before step 0 (this script and the recorder; the recorder):
a volatile reader matched after step 0 never gets it (a run's bag lacked step 0's truth and status)."""
CHECK_PERIOD_S = 0.2
"""Wall seconds between two checks that every child process is still alive."""


class OpenLoopBrake(Node):
    """Answers each lockstep step of the simulator with the sinusoid's torque; collects /sim_status.

    Step k is answered once the estimator has published both wheels' estimates of its latest
    tick <= k, as the controller does (docs/architecture.md): the simulator waits for the
    brake only, so a brake that did not wait would let it run ahead of the estimator, whose
    input queues (depth 1000) would then drop measurements.

    Parameters
    ----------
    brake : SinusoidBrake
        The torque law.
    decimation : int
        The estimator's tick period, plant steps.
    context : Context
        The rclpy context of the run.
    """

    def __init__(self, brake: SinusoidBrake, decimation: int, context: Context) -> None:
        super().__init__("open_loop_brake", context=context)
        self.brake = brake
        self.statuses: list[SimStatus] = []
        self.answered = 0
        self.first_step_wall: float | None = None
        self._decimation = decimation
        self._newest_tick = [-1, -1]
        self._pending: WheelStates | None = None
        msg = BrakeCommand()
        msg.pilot_demand = float(brake.max_torque)
        msg.slip_setpoint = [math.nan, math.nan]
        # No anti-skid: the command is fed forward, as the pilot's would be.
        msg.mode = [BrakeCommand.MODE_PILOT, BrakeCommand.MODE_PILOT]
        msg.status = f"open loop: {brake.bias:g} + {brake.amplitude:g} sin(2 pi {brake.frequency:g} t) N m"
        self._msg = msg
        subs = [
            self.create_subscription(WheelStates, "/wheel_states", self._on_wheels, QOS),
            # Only the step and its time are needed, but the simulator starts once min_subscribers listeners
            # are on /ground_speed too; raw=True keeps that subscription free of deserialization.
            self.create_subscription(GroundSpeed, "/ground_speed", self._ignore, QOS, raw=True),
            self.create_subscription(FrictionEstimate, "/friction_estimate", self._on_estimate, ESTIMATE_QOS),
            self.create_subscription(SimStatus, "/sim_status", self.statuses.append, QOS),
        ]
        self._pub = None
        self.waiter = SubscriptionWaiter(self, subs)

    @staticmethod
    def _ignore(_raw: bytes) -> None:
        return None

    def _on_wheels(self, wheels: WheelStates) -> None:
        if self.first_step_wall is None:
            self.first_step_wall = time.monotonic()
        # A newer step replaces an unanswered one: the simulator has moved on and would ignore it.
        self._pending = wheels
        self.answer_if_ready()

    def _on_estimate(self, estimate: FrictionEstimate) -> None:
        wheel = estimate.wheel
        self._newest_tick[wheel] = max(self._newest_tick[wheel], estimate.step)
        self.answer_if_ready()

    def answer_if_ready(self) -> None:
        """Answer the pending step once its estimates are in and every /brake_command reader has matched."""
        wheels = self._pending
        if wheels is None or min(self._newest_tick) < wheels.step - wheels.step % self._decimation:
            return
        # The simulator waits for the answer, so holding it until the recorder's reader has matched this
        # writer costs nothing, and a volatile command sent before would never reach the bag (a run lost
        # steps 0-2). The graph's discovery count, which the start-up waits on, comes before the match.
        if self._pub.get_subscription_count() < COMMAND_READERS:
            return
        self._pending = None
        msg = self._msg
        msg.header.stamp = wheels.header.stamp
        msg.step = wheels.step
        torque = self.brake.torque(wheels.header.stamp.sec + 1e-9 * wheels.header.stamp.nanosec)
        msg.torque[0] = msg.torque[1] = torque
        self._pub.publish(msg)
        self.answered += 1

    def start_commanding(self) -> None:
        """Create /brake_command; call once /wheel_states is matched, since the simulator starts on this publisher."""
        self._pub = self.create_publisher(BrakeCommand, "/brake_command", QOS)


def _check_alive(group: NodeGroup, allow_done: tuple[str, ...] = ()) -> None:
    for node in group.nodes:
        code = node.returncode
        if code is not None and not (code == 0 and node.name in allow_done):
            raise NodeFailedError(node.name, f"exited with status {code}", node.log_tail())


def run_graph_open_loop(config: OpenLoopConfig) -> OpenLoopRun:
    """Run the roll through the simulator, estimator and recorder processes with this process as the brake.

    Raises
    ------
    NodeFailedError
        A node exited with an error, did not connect, or the recorder missed messages; all nodes are stopped.
    TimeoutError
        The roll did not end within ``config.timeout``.
    FileExistsError
        ``out_dir/bag`` exists.
    """
    out = Path(config.out_dir)
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    bag = out / "bag"
    if bag.exists():
        raise FileExistsError(f"bag folder {bag} exists; choose another out_dir or remove it")
    with reserve_domain_id() as lease, NodeGroup(log_dir=logs) as group:
        env = lease.env()
        apply_to_current_process(lease)
        # A context of its own: the caller may run rclpy in another domain (the test suite does).
        context = Context()
        rclpy.init(context=context, domain_id=lease.domain_id)
        node = OpenLoopBrake(config.brake, config.estimator_setting("decimation"), context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            return _run(config, group, env, node, executor, bag)
        finally:
            node.waiter.destroy()
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)


def _run(
    config: OpenLoopConfig,
    group: NodeGroup,
    env: dict[str, str],
    node: OpenLoopBrake,
    executor: SingleThreadedExecutor,
    bag: Path,
) -> OpenLoopRun:
    group.add(graph_recorder(bag, env, group.log_dir).start())
    group.start(
        "ebrake_estimator",
        "estimator_node",
        env,
        node_name="estimator",
        params={"seed": config.seed, **config.estimator_params},
    )
    group.start(
        "ebrake_sim",
        "sim_node",
        env,
        node_name="sim",
        params={
            "scenario": config.scenario,
            "mode": "lockstep",
            "seed": config.seed,
            "min_subscribers": LISTENERS,
            "min_topic_subscribers": SIM_TOPIC_READERS,
            "touchdown_speed": float(config.touchdown_speed),
            "max_time": float(config.max_time),
        },
        use_sim_time=False,
    )

    def connected(topic: str, pubs: int, subs: int) -> None:
        try:
            wait_for_publishers(node, topic, pubs, config.startup_timeout, executor)
            wait_for_subscribers(node, topic, subs, config.startup_timeout, executor)
        except TimeoutError as exc:
            _check_alive(group)
            raise NodeFailedError("graph", str(exc)) from None

    connected("/wheel_states", 1, LISTENERS)
    node.start_commanding()
    connected("/friction_estimate", 1, 2)  # the recorder and the brake
    connected("/brake_command", 1, COMMAND_READERS)

    start = time.monotonic()
    next_check = start
    sim = next(n for n in group.nodes if n.name == "sim")
    while sim.returncode is None:
        now = time.monotonic()
        if now - start > config.timeout:
            raise TimeoutError(f"roll did not end within {config.timeout:.0f} s wall time")
        if now >= next_check:
            _check_alive(group)
            next_check = now + CHECK_PERIOD_S
        node.waiter.spin_once(0.05)
        node.answer_if_ready()  # a step held back for the match gets no callback
    end_wall = time.monotonic()
    if sim.returncode != 0:
        raise NodeFailedError("sim", f"exited with status {sim.returncode}", sim.log_tail())
    # The final status may still be in flight when the process exits.
    deadline = time.monotonic() + 2.0
    while not _finished(node.statuses) and time.monotonic() < deadline:
        node.waiter.spin_once(0.05)
    if not _finished(node.statuses):
        raise NodeFailedError("sim", "exited without a final /sim_status", sim.log_tail())
    _check_alive(group, allow_done=("sim",))
    final = node.statuses[-1]
    _await_recorded(bag, int(final.step), config)
    codes = group.stop_all()
    failed = {name: code for name, code in codes.items() if code not in (0, None)}
    if failed:
        name, code = next(iter(failed.items()))
        culprit = next(n for n in group.nodes if n.name == name)
        raise NodeFailedError(name, f"exited with status {code} at shutdown", culprit.log_tail())
    return OpenLoopRun(bag, final, end_wall - (node.first_step_wall or start), node.answered)


def _finished(statuses: list[SimStatus]) -> bool:
    return bool(statuses) and statuses[-1].state != SimStatus.STATE_RUNNING


def _await_recorded(bag: Path, last_step: int, config: OpenLoopConfig) -> None:
    """Wait until the recorder has acknowledged every step's truth, command and estimate.

    Stopping it earlier would drop what DDS has not delivered yet. The plant publishes the truth
    of steps 0..K, the brake answers 0..K-1, and the estimator publishes both wheels on every
    step that is a multiple of its decimation.
    """
    decimation = config.estimator_setting("decimation")
    expected = {
        "/ground_truth": last_step + 1,
        "/brake_command": last_step,
        "/friction_estimate": 2 * (last_step // decimation + 1),
    }
    done = wait_until(
        lambda: all(acknowledged_counts(bag).get(t, 0) >= n for t, n in expected.items()),
        config.startup_timeout,
        period=0.1,
    )
    if not done:
        raise NodeFailedError(
            "recorder",
            f"acknowledged {acknowledged_counts(bag)} of at least {expected} within {config.startup_timeout:.0f} s"
            + _missing_ticks(bag, last_step, decimation),
        )


def _missing_ticks(bag: Path, last_step: int, decimation: int) -> str:
    """``"; /friction_estimate lacks (wheel, step) ..."``: the estimator ticks the bag does not hold, or ``""``."""
    try:
        fields = read_bag(bag, ["/friction_estimate"]).topics["/friction_estimate"].fields
    except (KeyError, OSError, ValueError):
        return ""
    held = set(zip(fields["wheel"].tolist(), fields["step"].tolist(), strict=True))
    missing = [(w, k) for k in range(0, last_step + 1, decimation) for w in (0, 1) if (w, k) not in held]
    shown = ", ".join(map(str, missing[:20])) + (" ..." if len(missing) > 20 else "")
    return f"; /friction_estimate lacks (wheel, step) {shown}" if missing else ""


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    defaults = SinusoidBrake()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("out/open_loop"), help="report folder (replaced)")
    parser.add_argument("--seed", type=int, default=0, help="seed of sensor noise and MC dropout (>= 0)")
    parser.add_argument("--scenario", default="Wet", help="single-surface scenario (the paper's: Wet)")
    parser.add_argument("--bias", type=float, default=defaults.bias, help="mean brake torque, N m")
    parser.add_argument("--amplitude", type=float, default=defaults.amplitude, help="torque amplitude, N m")
    parser.add_argument("--frequency", type=float, default=defaults.frequency, help="sinusoid frequency, Hz")
    parser.add_argument("--touchdown-speed", type=float, default=0.0, help="initial speed, m/s; 0: aircraft's")
    parser.add_argument("--max-time", type=float, default=120.0, help="sim time after which the roll ends, s")
    parser.add_argument("--timeout", type=float, default=600.0, help="wall-clock bound of the roll, s")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.out.exists():
        shutil.rmtree(args.out)
    config = OpenLoopConfig(
        out_dir=args.out,
        seed=args.seed,
        scenario=args.scenario,
        brake=SinusoidBrake(bias=args.bias, amplitude=args.amplitude, frequency=args.frequency),
        touchdown_speed=args.touchdown_speed,
        max_time=args.max_time,
        timeout=args.timeout,
    )
    started = time.monotonic()
    try:
        run = run_graph_open_loop(config)
    except NodeFailedError as exc:
        print(f"open_loop: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("open_loop: interrupted; every node was stopped", file=sys.stderr)
        return 130
    metrics = analyse(run, config)
    metrics["run"]["total_wall_time_s"] = round(time.monotonic() - started, 1)
    command = "python scripts/open_loop.py " + " ".join(argv if argv is not None else sys.argv[1:])
    metrics["command"] = command.strip()
    (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    write_report(metrics, args.out, metrics["command"])
    left = metrics["wheels"]["wheel_0"]
    print(
        json.dumps(
            {
                "run": metrics["run"],
                "rmse_all": left["all"]["rmse"],
                "rmse_low_slip": left["low_slip"]["rmse"],
                "rmse_high_slip": left["high_slip"]["rmse"],
                "normalized_sigma": left["normalized_sigma"],
            },
            indent=2,
        )
    )
    print(f"report: {args.out / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
