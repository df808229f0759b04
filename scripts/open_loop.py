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
from dataclasses import asdict, dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # reports are files; no display is needed or assumed
import matplotlib.pyplot as plt
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ebrake_bringup.bag import BagData, acknowledged_counts, read_bag
from ebrake_bringup.domain import apply_to_current_process, reserve_domain_id
from ebrake_bringup.graph import wait_for_publishers, wait_for_subscribers
from ebrake_bringup.graph_run import NodeFailedError
from ebrake_bringup.orchestrator import graph_recorder
from ebrake_bringup.processes import NodeGroup, wait_until
from ebrake_common.aircraft import AircraftParams, load_aircraft
from ebrake_common.friction import Burckhardt
from ebrake_common.ros.wait_set import SubscriptionWaiter
from ebrake_estimator.metrics import LOW_SLIP, summarize
from ebrake_estimator.pipeline import EstimatorSettings
from ebrake_estimator.reconstruction import Rejection, reconstruct_batch
from ebrake_msgs.msg import BrakeCommand, FrictionEstimate, GroundSpeed, SimStatus, WheelStates
from ebrake_sim.runway import load_scenario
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
READ_TOPICS = ("/ground_speed", "/wheel_states", "/ground_truth", "/friction_estimate", "/brake_command", "/sim_status")
FORMED = (FrictionEstimate.STATUS_OK, FrictionEstimate.STATUS_DEGRADED)
"""Statuses whose estimate carries a finite lambda*_hat and sigma (what the metrics score)."""
STATUS_NAMES = {
    FrictionEstimate.STATUS_WARMING_UP: "warming_up",
    FrictionEstimate.STATUS_OK: "ok",
    FrictionEstimate.STATUS_DEGRADED: "degraded",
    FrictionEstimate.STATUS_STALE: "stale",
    FrictionEstimate.STATUS_INVALID: "invalid",
}
PAIR_TOLERANCE = 1e-12
"""Largest difference between a published pair and its batch reconstruction from the bag (both forms are
bit-identical by design; anything larger means the bag lacks a measurement the estimator had)."""


@dataclass(frozen=True)
class OpenLoopConfig:
    """One open-loop run through the graph.

    Parameters
    ----------
    out_dir : Path
        Folder for the bag, the node logs, the figures and the report.
    seed : int
        Seed of the sensor noise and of the MC-dropout masks, >= 0.
    scenario : str
        Runway scenario with one surface under both wheels (the paper's experiment: ``Wet``), so
        that one friction curve and one lambda* hold for the whole roll.
    brake : SinusoidBrake
        The open-loop torque.
    touchdown_speed : float
        Initial ground speed, m/s; 0 takes the aircraft file's (50 m/s).
    max_time : float
        Sim time after which the roll ends if it has not stopped, s, > 0.
    estimator_params : dict
        Extra ROS parameters of the estimator node.
    timeout : float
        Wall-clock bound on the roll, s, > 0.
    startup_timeout : float
        Wall-clock bound on discovery of each connection and on the recorder's last write, s, > 0.
    """

    out_dir: Path
    seed: int = 0
    scenario: str = "Wet"
    brake: SinusoidBrake = field(default_factory=SinusoidBrake)
    touchdown_speed: float = 0.0
    max_time: float = 120.0
    estimator_params: dict[str, object] = field(default_factory=dict)
    timeout: float = 600.0
    startup_timeout: float = 30.0

    def __post_init__(self) -> None:
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ValueError(f"OpenLoopConfig.seed must be an integer >= 0, got {self.seed!r}")
        segments = load_scenario(self.scenario).segments
        if len(segments) != 1 or len(set(segments[0].surfaces)) != 1:
            raise ValueError(f"OpenLoopConfig.scenario must have one surface under both wheels, got {self.scenario!r}")
        if not self.touchdown_speed >= 0.0:
            raise ValueError(f"OpenLoopConfig.touchdown_speed must be >= 0 m/s, got {self.touchdown_speed!r}")
        for name in ("max_time", "timeout", "startup_timeout"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"OpenLoopConfig.{name} must be a finite number > 0 s, got {value!r}")


@dataclass(frozen=True)
class OpenLoopRun:
    """What the graph run produced.

    Attributes
    ----------
    bag : Path
        The rosbag2 folder.
    final_status : SimStatus
        The simulator's last status (ABORTED with reason max_time when the roll was cut short).
    roll_wall_time : float
        Wall seconds from the first simulated step to the end of the roll, s.
    answered : int
        Steps this script's brake answered.
    """

    bag: Path
    final_status: SimStatus
    roll_wall_time: float
    answered: int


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


def _estimator_setting(config: OpenLoopConfig, name: str):
    """An estimator node parameter of the run: the override, else the node's default (EstimatorSettings)."""
    return config.estimator_params.get(name, getattr(EstimatorSettings(), name))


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
        node = OpenLoopBrake(config.brake, _estimator_setting(config, "decimation"), context)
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
    decimation = _estimator_setting(config, "decimation")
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


# --------------------------------------------------------------------------------------------
# Analysis of the bag


@dataclass(frozen=True)
class WheelEstimates:
    """One wheel's estimator ticks from the bag, with the window each estimate was formed on.

    Attributes
    ----------
    time : np.ndarray
        Sim time of the tick, s.
    optimal_slip, sigma, normalized_sigma : np.ndarray
        lambda*_hat, its sigma and sigma / lambda*_hat, 1 (NaN when not formed).
    status : np.ndarray
        FrictionEstimate.STATUS_* per tick.
    slip, friction : np.ndarray
        The latest reconstructed pair the message carries, 1 (NaN while the window is empty).
    window_slip : np.ndarray
        Mean slip of the window's 15 pairs, from the batch reconstruction of the recorded
        measurements, 1 (NaN where the window is not full).
    truth : np.ndarray
        True lambda* under the wheel at the tick, 1.
    """

    time: np.ndarray
    optimal_slip: np.ndarray
    sigma: np.ndarray
    normalized_sigma: np.ndarray
    status: np.ndarray
    slip: np.ndarray
    friction: np.ndarray
    window_slip: np.ndarray
    truth: np.ndarray

    @property
    def formed(self) -> np.ndarray:
        """Ticks with an estimate (OK or DEGRADED)."""
        return np.isin(self.status, FORMED)


def _by_step(fields: dict[str, np.ndarray], name: str) -> dict[str, np.ndarray]:
    """Rows of a per-step topic sorted by step; every step 0..K exactly once, as lockstep publishes it."""
    steps = fields["step"].astype(np.int64)
    order = np.argsort(steps, kind="stable")
    if not np.array_equal(steps[order], np.arange(len(steps))):
        raise ValueError(f"{name}: the bag does not hold every step exactly once")
    return {key: values[order] for key, values in fields.items()}


def wheel_estimates(data: BagData, aircraft: AircraftParams, window: int) -> tuple[list[WheelEstimates], dict]:
    """Both wheels' ticks from a bag, each with its window slip; and the reconstruction's rejection counts.

    The estimator's pairs are rebuilt with :func:`reconstruct_batch` (the default
    ``ReconstructionConfig``, as the node runs it) from the recorded measurements; the
    window of the tick at step k is the latest ``window`` valid pairs at steps <= k, as in
    ``SlipWindow``. Each formed estimate's newest pair must equal the pair its message
    carries, which proves that the bag holds what the estimator saw.

    Raises
    ------
    ValueError
        A step missing from a per-step topic, or a published pair the reconstruction does not reproduce.
    """
    speed = _by_step(data["/ground_speed"], "/ground_speed")
    wheels = _by_step(data["/wheel_states"], "/wheel_states")
    truth = _by_step(data["/ground_truth"], "/ground_truth")
    t = wheels["header.stamp"]
    batch = reconstruct_batch(t, speed["speed"], wheels["angular_rate"], wheels["brake_torque"], aircraft)
    est = data["/friction_estimate"]
    out = []
    rejected: dict[str, dict[str, float]] = {}
    for wheel in (0, 1):
        rows = np.flatnonzero(est["wheel"] == wheel)
        rows = rows[np.argsort(est["step"][rows], kind="stable")]
        ticks = est["step"][rows].astype(np.int64)
        valid = np.flatnonzero(batch.valid[:, wheel])
        held = np.searchsorted(valid, ticks, side="right")  # valid pairs at steps <= tick
        window_slip = np.full(len(ticks), np.nan)
        newest = np.full((len(ticks), 2), np.nan)
        for j, n in enumerate(held):
            if n >= window:
                window_slip[j] = batch.slip[valid[n - window : n], wheel].mean()
            if n:
                newest[j] = batch.slip[valid[n - 1], wheel], batch.mu[valid[n - 1], wheel]
        status = est["status"][rows].astype(int)
        formed = np.isin(status, FORMED)
        published = np.column_stack([est["slip"][rows], est["friction"][rows]])
        gap = np.abs(published[formed] - newest[formed])
        if gap.size and not np.nanmax(gap) <= PAIR_TOLERANCE:
            raise ValueError(f"wheel {wheel}: published pairs differ from the reconstruction by {np.nanmax(gap):.3g}")
        out.append(
            WheelEstimates(
                time=t[ticks],
                optimal_slip=est["optimal_slip"][rows],
                sigma=est["sigma"][rows],
                normalized_sigma=est["normalized_sigma"][rows],
                status=status,
                slip=published[:, 0],
                friction=published[:, 1],
                window_slip=window_slip,
                truth=truth["optimal_slip"][ticks, wheel],
            )
        )
        reasons = batch.reason[:, wheel]
        rejected[f"wheel_{wheel}"] = {
            "accepted_fraction": float(np.mean(reasons == 0)),
            **{f"{r.name.lower()}_fraction": float(np.mean(reasons == r.value)) for r in Rejection},
        }
    return out, rejected


def wheel_metrics(w: WheelEstimates) -> dict[str, object]:
    """Accuracy and uncertainty of one wheel's formed estimates, overall and by window slip (< / >= LOW_SLIP)."""
    f = w.formed
    out: dict[str, object] = {
        "status_counts": {name: int(np.sum(w.status == s)) for s, name in STATUS_NAMES.items()},
        **summarize(w.optimal_slip[f], w.truth[f], w.window_slip[f], w.sigma[f]),
    }
    low = f & (w.window_slip < LOW_SLIP)
    high = f & (w.window_slip >= LOW_SLIP)
    nu_low = float(np.mean(w.normalized_sigma[low])) if low.any() else math.nan
    nu_high = float(np.mean(w.normalized_sigma[high])) if high.any() else math.nan
    out["normalized_sigma"] = {"mean_low_slip": nu_low, "mean_high_slip": nu_high, "ratio_low_high": nu_low / nu_high}
    return out


def plant_summary(data: BagData) -> dict[str, float]:
    """How much of the slip range the roll explored (true slip of the left wheel, fraction of steps)."""
    slip = _by_step(data["/ground_truth"], "/ground_truth")["slip"][:, 0]
    bands = {"below_0.02": slip < 0.02, "0.02_to_0.08": (slip >= 0.02) & (slip < LOW_SLIP)}
    bands |= {"0.08_to_0.3": (slip >= LOW_SLIP) & (slip < 0.3), "0.3_to_0.99": (slip >= 0.3) & (slip < 0.99)}
    bands["locked_0.99_up"] = slip >= 0.99
    return {
        "slip_min": float(slip.min()),
        "slip_max": float(slip.max()),
        **{f"time_fraction_{name}": float(np.mean(mask)) for name, mask in bands.items()},
    }


def design_figures(brake: SinusoidBrake, aircraft: AircraftParams, curve: Burckhardt, speeds: tuple[float, float]):
    """The sinusoid's landmarks on the model: per-wheel torques at touchdown and at the stop speed, N m."""
    r = aircraft.wheel_radius
    low, high = brake.bias - brake.amplitude, brake.bias + brake.amplitude
    grid = np.linspace(0.0, curve.optimal_slip, 20001)

    def slip_at(torque: float, speed: float) -> float:
        mu = torque / (r * aircraft.normal_load(speed))
        return float(grid[np.searchsorted(np.asarray(curve.mu(grid)), mu)]) if mu < curve.peak_friction else math.nan

    rows = {}
    for label, v in zip(("touchdown", "stop"), speeds, strict=True):
        load = aircraft.normal_load(v)
        rows[label] = {
            "speed_m_s": v,
            "peak_torque_n_m": r * curve.peak_friction * load,
            "spin_up_torque_n_m": r * float(curve.mu(1.0)) * load,
            "slip_at_min_torque": slip_at(low, v),
        }
    rate = 2 * math.pi * brake.frequency * brake.amplitude
    return {"min_torque_n_m": low, "max_torque_n_m": high, "peak_rate_n_m_s": rate, **rows}


def plot_fig3a(
    w: WheelEstimates, truth_time: np.ndarray, truth_slip: np.ndarray, surface: str, curve: Burckhardt, path: Path
) -> None:
    """(lambda, mu) pairs over the true curve, coloured by normalized sigma; slip over time."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 8), height_ratios=(3, 2))
    grid = np.linspace(0.0, 1.0, 1001)
    top.plot(grid, curve.mu(grid), color="k", lw=1.2, label=f"true {surface} curve")
    top.axvline(curve.optimal_slip, color="k", ls=":", lw=0.8, label=f"lambda* = {curve.optimal_slip:.3f}")
    f = w.formed
    dots = top.scatter(w.slip[f], w.friction[f], c=w.normalized_sigma[f], s=8, cmap="viridis", zorder=3)
    fig.colorbar(dots, ax=top, label="normalized sigma  sigma / lambda*_hat")
    top.set_xlabel("slip lambda")
    top.set_ylabel("friction mu")
    top.set_title("(a) reconstructed pairs at the estimator ticks (left wheel)")
    top.legend(loc="lower right")
    bottom.plot(truth_time, truth_slip, color="0.6", lw=0.8, label="true slip")
    bottom.plot(w.time[f], w.slip[f], ".", ms=2.5, color="C0", label="reconstructed slip (formed estimates)")
    bottom.axhline(LOW_SLIP, color="C3", ls="--", lw=0.8, label=f"slip {LOW_SLIP}")
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel("slip lambda")
    bottom.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_fig3b(w: WheelEstimates, threshold: float, path: Path) -> None:
    """lambda*_hat (+-2 sigma) against lambda* over time; normalized sigma over time."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    f = w.formed
    low = f & (w.window_slip < LOW_SLIP)
    high = f & (w.window_slip >= LOW_SLIP)
    top.plot(w.time, w.truth, color="k", lw=1.2, label="true lambda*")
    top.errorbar(w.time[f], w.optimal_slip[f], yerr=2 * w.sigma[f], fmt="none", ecolor="0.8", lw=0.6)
    top.plot(w.time[low], w.optimal_slip[low], ".", ms=3, color="C1", label=f"lambda*_hat, window slip < {LOW_SLIP}")
    top.plot(w.time[high], w.optimal_slip[high], ".", ms=3, color="C0", label=f"lambda*_hat, window slip >= {LOW_SLIP}")
    top.set_ylabel("optimal slip")
    top.set_title("(b) estimate +-2 sigma and normalized uncertainty (left wheel)")
    top.legend(loc="upper right", fontsize=8)
    bottom.plot(w.time[low], w.normalized_sigma[low], ".", ms=3, color="C1")
    bottom.plot(w.time[high], w.normalized_sigma[high], ".", ms=3, color="C0")
    bottom.axhline(threshold, color="C3", ls="--", lw=0.8, label=f"DEGRADED above {threshold:g}")
    bottom.set_yscale("log")
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel("sigma / lambda*_hat")
    bottom.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def analyse(run: OpenLoopRun, config: OpenLoopConfig) -> dict[str, object]:
    """Read the bag, score the estimates, write the figures; returns the metrics (without wall times)."""
    data = read_bag(run.bag, READ_TOPICS)
    aircraft = load_aircraft()
    window = _estimator_setting(config, "window")
    wheels, rejected = wheel_estimates(data, aircraft, window)
    surface, curve = load_scenario(config.scenario).surface_at(0.0, 0)
    truth = _by_step(data["/ground_truth"], "/ground_truth")
    out = Path(config.out_dir)
    plot_fig3a(wheels[0], truth["header.stamp"], truth["slip"][:, 0], surface, curve, out / "fig3a_slip_friction.png")
    threshold = float(_estimator_setting(config, "degraded_threshold"))
    plot_fig3b(wheels[0], threshold, out / "fig3b_estimate.png")
    touchdown = config.touchdown_speed or aircraft.touchdown_speed
    status = run.final_status
    return {
        "config": {
            "scenario": config.scenario,
            "seed": config.seed,
            "brake": asdict(config.brake),
            "touchdown_speed_m_s": touchdown,
            "max_time_s": config.max_time,
            "estimator_decimation": _estimator_setting(config, "decimation"),
            "estimator_params": config.estimator_params,
        },
        "design": design_figures(config.brake, aircraft, curve, (touchdown, 5.0)),
        "run": {
            "steps": int(status.step),
            "sim_time_s": float(status.elapsed),
            "reason": status.reason,
            "missed_steps": int(status.missed_steps),
            "rejected_commands": int(status.rejected_commands),
            "answered_steps": run.answered,
            "roll_wall_time_s": round(run.roll_wall_time, 3),
            "real_time_factor": round(float(status.elapsed) / run.roll_wall_time, 3),
        },
        "plant": plant_summary(data),
        "reconstruction_rejections": rejected,
        "true_optimal_slip": float(curve.optimal_slip),
        "wheels": {f"wheel_{i}": wheel_metrics(w) for i, w in enumerate(wheels)},
    }


def _fmt(value: object) -> str:
    return f"{value:.4f}" if isinstance(value, float) else str(value)


def write_report(metrics: dict, out: Path, command: str) -> None:
    """``report.md``: what was run, the sinusoid's design figures, the accuracy table and the paper's claims."""
    run, design, plant = metrics["run"], metrics["design"], metrics["plant"]
    brake = metrics["config"]["brake"]
    lines = [
        "# Open-loop experiment (paper section IV-A, Fig. 3)",
        "",
        f"Command: `{command}`",
        "",
        f"Scenario {metrics['config']['scenario']} (true lambda* = {metrics['true_optimal_slip']:.4f}), seed"
        f" {metrics['config']['seed']}, touchdown {metrics['config']['touchdown_speed_m_s']:g} m/s; brake torque"
        f" per wheel T = clip({brake['bias']:g} + {brake['amplitude']:g} sin(2 pi {brake['frequency']:g} t), 0,"
        f" {brake['max_torque']:g}) N m. Simulator and estimator nodes in lockstep; this script is the brake.",
        "",
        f"Roll: {run['steps']} steps, {run['sim_time_s']:.2f} s sim ({run['reason']}), {run['roll_wall_time_s']:.1f} s"
        f" wall (x{run['real_time_factor']:.2f} real time), missed {run['missed_steps']}, rejected commands"
        f" {run['rejected_commands']}.",
        "",
        "## Sinusoid against the model",
        "",
        "| at | speed [m/s] | peak friction torque r mu* F_z [N m] | spin-up torque r mu(1) F_z [N m]"
        " | slip at the minimum torque |",
        "|---|---|---|---|---|",
    ]
    for label in ("touchdown", "stop"):
        row = design[label]
        lines.append(
            f"| {label} | {row['speed_m_s']:g} | {row['peak_torque_n_m']:.0f} | {row['spin_up_torque_n_m']:.0f}"
            f" | {row['slip_at_min_torque']:.4f} |"
        )
    lines += [
        "",
        f"Torque range {design['min_torque_n_m']:g} to {design['max_torque_n_m']:g} N m, peak rate"
        f" {design['peak_rate_n_m_s']:.0f} N m/s. True slip of the left wheel: {plant['slip_min']:.4f} to"
        f" {plant['slip_max']:.4f}; fraction of steps "
        + ", ".join(f"{k.removeprefix('time_fraction_')} {v:.3f}" for k, v in plant.items() if k.startswith("time_")),
        "",
        "## Estimates (formed = OK or DEGRADED; window slip = mean slip of the 15 pairs)",
        "",
        "| wheel | statuses | RMSE all | RMSE slip < 0.08 (n) | RMSE slip >= 0.08 (n) | 95 % coverage < / >="
        " | mean sigma/lambda*_hat < / >= | ratio |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, w in metrics["wheels"].items():
        counts = ", ".join(f"{k} {v}" for k, v in w["status_counts"].items() if v)
        nu = w["normalized_sigma"]
        lo, hi = w["low_slip"], w["high_slip"]
        lines.append(
            f"| {name} | {counts} | {_fmt(w['all']['rmse'])} | {_fmt(lo['rmse'])} ({lo['n']:.0f}) |"
            f" {_fmt(hi['rmse'])} ({hi['n']:.0f}) | {_fmt(lo.get('coverage'))} / {_fmt(hi.get('coverage'))} |"
            f" {_fmt(nu['mean_low_slip'])} / {_fmt(nu['mean_high_slip'])} | {_fmt(nu['ratio_low_high'])} |"
        )
    left = metrics["wheels"]["wheel_0"]
    larger_error = left["low_slip"]["rmse"] > left["high_slip"]["rmse"]
    larger_sigma = left["normalized_sigma"]["ratio_low_high"] > 1.0
    lines += [
        "",
        "Paper's claims (left wheel):",
        "",
        f"- uncertainty larger at low slip: {'holds' if larger_sigma else 'does not hold'} (mean normalized sigma"
        f" {_fmt(left['normalized_sigma']['mean_low_slip'])} at < 0.08 vs"
        f" {_fmt(left['normalized_sigma']['mean_high_slip'])} at >= 0.08);",
        f"- estimates more accurate at larger slip: {'holds' if larger_error else 'does not hold'} (RMSE"
        f" {_fmt(left['low_slip']['rmse'])} vs {_fmt(left['high_slip']['rmse'])}).",
        "",
        "Figures: `fig3a_slip_friction.png` (pairs over the true curve, slip over time),"
        " `fig3b_estimate.png` (estimate and normalized sigma over time). Numbers: `metrics.json`.",
        "",
    ]
    (out / "report.md").write_text("\n".join(lines))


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
