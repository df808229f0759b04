"""Run one landing through the real ROS graph: every node a separate process over DDS.

The orchestrator reserves a ROS_DOMAIN_ID, starts the recorder, the estimator, the
controller and the simulator, waits on the graph until each one's topics are connected,
lets the simulator run the roll in lockstep (or wall-clock) mode to its end, and stops
everything. A child that exits with an error, or Ctrl-C, stops all the others; the
failure names the node. Nothing is left running in any case.

For fault injection (``ebrake_bringup.fault_injector``) a run can remap topics of a node
(``GraphRunConfig.remaps``) and carry hooks (``GraphRunConfig.hooks``, see :class:`~ebrake_bringup.graph_run.GraphHook`)
that start extra processes before the simulator and act during the roll (kill, restart or pause
a node, set parameters); a node a hook stops on purpose is not a failure of the run.
"""

from __future__ import annotations

import secrets
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from ebrake_bringup.bag import acknowledged_counts
from ebrake_bringup.completeness import TopicLoss, bag_losses
from ebrake_bringup.domain import apply_to_current_process, reserve_domain_id
from ebrake_bringup.graph import wait_for_publishers, wait_for_subscribers
from ebrake_bringup.graph_run import GraphHook, GraphRun, GraphRunConfig, GraphRunResult, NodeFailedError
from ebrake_bringup.processes import NodeGroup, NodeProcess
from ebrake_bringup.recorder import recorder_process
from ebrake_common.stall import STALL_EXIT, stalled_node
from ebrake_msgs.msg import BrakeCommand, SimStatus, WheelStates
from ebrake_sim.plant import LandingConfig

GRAPH_TOPICS = (
    "/clock:rosgraph_msgs/msg/Clock",
    "/ground_speed:ebrake_msgs/msg/GroundSpeed",
    "/wheel_states:ebrake_msgs/msg/WheelStates",
    "/ground_truth:ebrake_msgs/msg/GroundTruth",
    "/sim_status:ebrake_msgs/msg/SimStatus",
    "/friction_estimate:ebrake_msgs/msg/FrictionEstimate",
    "/brake_command:ebrake_msgs/msg/BrakeCommand",
    "/diagnostics:diagnostic_msgs/msg/DiagnosticArray",
)
"""What a graph run records, typed so the recorder subscribes before any publisher exists."""
LATCHED_TOPICS = ("/friction_estimate",)
"""Recorded transient-local: estimates are latched (depth 1000), so those sent before the estimator's writer
matched the recorder's reader still reach the bag (discovery is per pair; docs/recording.md, ``--latched``)."""


def graph_recorder(bag: Path, env: dict[str, str], log_dir: Path) -> NodeProcess:
    """The (not yet started) recorder of a graph run: GRAPH_TOPICS into ``bag``, LATCHED_TOPICS transient-local."""
    return recorder_process(bag, env, GRAPH_TOPICS, log_dir / "recorder.log", latched=LATCHED_TOPICS)


def _failure(node: NodeProcess, detail: str) -> NodeFailedError:
    """The error for a node that exited: a lockstep stall names the node that stalled, not the one that waited."""
    log = node.log_tail()
    if node.returncode == STALL_EXIT:
        stalled = stalled_node(log)
        if stalled is not None and stalled != node.name:
            return NodeFailedError(stalled, f"stalled in lockstep ({node.name} {detail}, waiting for it)", log)
        return NodeFailedError(node.name, f"stalled in lockstep ({detail})", log)
    return NodeFailedError(node.name, detail, log)


def _check_alive(
    group: NodeGroup, allow_done: tuple[str, ...] = (), expected: set[int] | frozenset = frozenset()
) -> None:
    for node in group.nodes:
        code = node.returncode
        if code is not None and id(node) not in expected and not (code == 0 and node.name in allow_done):
            raise _failure(node, f"exited with status {code}")


class _Progress:
    """The newest step the simulator published and the newest one the controller answered.

    Subscribed only once a roll looks stalled (best effort, keep last): at 1 kHz the orchestrator's
    executor would otherwise turn once per message for the whole roll.
    """

    LISTEN_S = 2.0
    """Wall seconds of listening (discovery included) before the verdict, s."""

    def __init__(self, node: Node, executor: Executor) -> None:
        self.published = -1
        self.answered = -1
        subs = [
            node.create_subscription(WheelStates, "/wheel_states", self._on_wheels, qos_profile_sensor_data),
            node.create_subscription(BrakeCommand, "/brake_command", self._on_command, qos_profile_sensor_data),
        ]
        deadline = time.monotonic() + self.LISTEN_S
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        for sub in subs:
            node.destroy_subscription(sub)

    def _on_wheels(self, msg: WheelStates) -> None:
        self.published = max(self.published, int(msg.step))

    def _on_command(self, msg: BrakeCommand) -> None:
        self.answered = max(self.answered, int(msg.step))


def _stall_culprit(group: NodeGroup, node: Node, executor: Executor) -> tuple[str, str]:
    """Who holds a stalled roll up, and why: a stopped process first, else the side that is behind."""
    progress = _Progress(node, executor)
    for proc in group.nodes:
        if proc.returncode is None and _process_state(proc.process.pid) in ("T", "t"):
            return proc.name, "its process is stopped (SIGSTOP)"
    seen = f"the sim published step {progress.published}, the controller answered step {progress.answered}"
    if progress.answered < progress.published:
        return "controller", f"no command for the newest step ({seen})"
    return "sim", f"no new step ({seen})"


def _process_state(pid: int) -> str:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return "?"
    return stat.rpartition(")")[2].split()[0]


def _remap_args(rules: Sequence[str]) -> list[str]:
    return ["--ros-args", *[arg for rule in rules for arg in ("-r", rule)], "--"] if rules else []


def _call_hooks(hooks: Sequence[GraphHook], method: str, run: GraphRun) -> None:
    for hook in hooks:
        call = getattr(hook, method, None)
        if call is not None:
            call(run)


RECORD_SETTLE_S = 2.0
"""Wall seconds without a new acknowledgement after which the recorder counts as done with the roll, s."""


def _published(final: SimStatus) -> dict[str, tuple[int, int]]:
    """Recorded topic to (messages published, steps between two of them) over the roll, from the final status.

    A topic the simulator publishes under another name (remapped for fault injection) is not recorded.
    """
    recorded = {spec.partition(":")[0] for spec in GRAPH_TOPICS}
    counts = zip(final.topics, final.published, final.every, strict=True)
    return {t: (int(n), int(e)) for t, n, e in counts if t in recorded}


def _await_recorded(bag: Path, expected: dict[str, int], timeout: float) -> None:
    """Wait until the recorder has acknowledged ``expected`` messages per topic (what the simulator published).

    Stopping the recorder earlier would drop what DDS has not delivered yet. How many commands the
    controller sent is not known here (it may skip steps), so only the simulator's topics are waited
    for: until they are complete, or nothing new was acknowledged for ``RECORD_SETTLE_S``, or
    ``timeout``; what is then still missing is told from the closed bag (:func:`bag_losses`).
    """
    deadline = time.monotonic() + timeout
    counts = acknowledged_counts(bag)
    changed = time.monotonic()
    while time.monotonic() < deadline:
        if all(counts.get(t, 0) >= n for t, n in expected.items()):
            break
        time.sleep(0.1)
        now_counts = acknowledged_counts(bag)
        if now_counts != counts:
            counts, changed = now_counts, time.monotonic()
        elif time.monotonic() - changed > RECORD_SETTLE_S:
            break


def run_graph(config: GraphRunConfig) -> GraphRunResult:
    """Run one landing through the graph; see the module docstring.

    Raises
    ------
    NodeFailedError
        A node exited with an error or did not connect in time; all nodes are stopped.
        A roll that stalls (``config.stall_timeout``) or does not end within ``config.timeout`` names the
        node that holds it up.
    """
    out = Path(config.out_dir)
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    bag = out / "bag" if config.record else None
    with reserve_domain_id() as lease, NodeGroup(log_dir=logs) as group:
        env = lease.env()
        apply_to_current_process(lease)
        # A context of its own: the caller may run rclpy in another domain (the test suite does).
        context = Context()
        rclpy.init(context=context, domain_id=lease.domain_id)
        node = rclpy.create_node("ebrake_orchestrator", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            return _run(config, group, env, node, executor, bag)
        except NodeFailedError as exc:
            # Said at once: stopping the others can take seconds (a node still importing finishes first).
            print(f"orchestrator: node {exc.node!r} failed: {exc.detail}; stopping the others", file=sys.stderr)
            raise
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)


def _run(
    config: GraphRunConfig, group: NodeGroup, env: dict[str, str], node, executor: Executor, bag: Path | None
) -> GraphRunResult:
    statuses: list[SimStatus] = []
    node.create_subscription(
        SimStatus, "/sim_status", statuses.append, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    )
    listeners = 2  # estimator and controller read the wheel states
    if bag is not None:
        if bag.exists():
            raise FileExistsError(f"bag folder {bag} exists; choose another out_dir or remove it")
        group.add(graph_recorder(bag, env, group.log_dir).start())
        listeners += 1
    seed = {"seed": config.seed}
    # The simulator applies only commands carrying this run's session (an impostor in the domain cannot brake).
    session = {"session": secrets.randbelow(2**63 - 1) + 1}
    # The estimator and the controller check each message's stamp against its step at the plant rate.
    rate = {"rate_hz": float(config.sim_params["rate_hz"])} if "rate_hz" in config.sim_params else {}
    group.start(
        "ebrake_estimator",
        "estimator_node",
        env,
        node_name="estimator",
        params={**seed, **rate, **({"kind": "rls"} if config.policy == "rls" else {}), **config.estimator_params},
        extra_args=_remap_args(config.remaps.get("estimator", ())),
    )
    group.start(
        "ebrake_controller",
        "controller_node",
        env,
        node_name="controller",
        params={
            "policy": config.policy,
            "command_readers": 1 + (bag is not None),  # the simulator, the recorder
            **session,
            **rate,
            **config.controller_params,
        },
        extra_args=_remap_args(config.remaps.get("controller", ())),
    )
    run = GraphRun(config, group, env, node, statuses, bag)
    try:
        return _roll(config, run, executor, listeners, session)
    finally:
        _call_hooks(config.hooks, "finish", run)


def _roll(
    config: GraphRunConfig, run: GraphRun, executor: Executor, listeners: int, session: dict[str, int]
) -> GraphRunResult:
    group, env, node, statuses, bag = run.group, run.env, run.node, run.statuses, run.bag
    seed = {"seed": config.seed}
    # Readers the simulator waits for on its other topics before step 0 (the measurement topics have min_subscribers):
    # one whose discovery is late would lose the first steps. /clock is left out: how many readers each node's
    # time source and waits open there is theirs to change.
    truth_readers = (bag is not None) + (config.controller_params.get("policy", config.policy) == "oracle")
    status_readers = 1 + (bag is not None)  # this node's and the recorder's
    topic_subscribers = f"/sim_status={status_readers}" + (f",/ground_truth={truth_readers}" if truth_readers else "")
    _call_hooks(config.hooks, "before_sim", run)
    group.start(
        "ebrake_sim",
        "sim_node",
        env,
        node_name="sim",
        params={
            "scenario": config.scenario,
            "mode": config.mode,
            "min_subscribers": listeners,
            "min_topic_subscribers": topic_subscribers,
            **({"actuator": config.actuator} if config.actuator else {}),
            **seed,
            **session,
            **config.sim_params,
        },
        extra_args=_remap_args(config.remaps.get("sim", ())),
        use_sim_time=False,
    )

    def alive() -> None:
        _check_alive(group, expected=run.expected_exits)

    def connected(topic: str, pubs: int, subs: int) -> None:
        # Each turn also checks the processes: a node that dies while the graph connects is named at once.
        try:
            if pubs:
                wait_for_publishers(node, topic, pubs, config.startup_timeout, executor, check=alive)
            if subs:
                wait_for_subscribers(node, topic, subs, config.startup_timeout, executor, check=alive)
        except TimeoutError as exc:
            _check_alive(group, expected=run.expected_exits)
            raise NodeFailedError("graph", str(exc)) from None

    connected("/wheel_states", 1, listeners)
    connected("/friction_estimate", 1, 1 + (bag is not None))
    connected("/brake_command", 1, 1 + (bag is not None))

    start = time.monotonic()
    first_step_wall: float | None = None
    sim = next(n for n in group.nodes if n.name == "sim")
    seen, last_progress = len(statuses), start
    while sim.returncode is None:
        now = time.monotonic()
        if now - start > config.timeout:
            culprit, why = _stall_culprit(group, node, executor)
            raise NodeFailedError(culprit, f"roll did not end within {config.timeout:.0f} s wall time: {why}")
        if len(statuses) != seen:
            seen, last_progress = len(statuses), now
        elif now - last_progress > config.stall_timeout:
            culprit, why = _stall_culprit(group, node, executor)
            raise NodeFailedError(culprit, f"stalled: no roll progress for {config.stall_timeout:.0f} s wall: {why}")
        _check_alive(group, expected=run.expected_exits)
        executor.spin_once(timeout_sec=0.05)
        if first_step_wall is None and statuses:
            first_step_wall = time.monotonic()
        _call_hooks(config.hooks, "poll", run)
    end_wall = time.monotonic()
    if sim.returncode != 0:
        _check_alive(group, allow_done=(), expected=run.expected_exits | {id(sim)})  # a stalled controller first
        raise _failure(sim, f"exited with status {sim.returncode}")
    # The FINISHED status may still be in flight when the process exits.
    deadline = time.monotonic() + 2.0
    while not (statuses and statuses[-1].state != SimStatus.STATE_RUNNING) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    _check_alive(group, allow_done=("sim",), expected=run.expected_exits)
    final = statuses[-1] if statuses else None
    recorder_stopped = any(n.name == "recorder" and id(n) in run.expected_exits for n in group.nodes)
    published = _published(final) if final is not None else {}
    if bag is not None and published and not recorder_stopped:
        _await_recorded(bag, {t: n for t, (n, _) in published.items()}, config.startup_timeout)
    codes = group.stop_all()
    failed = [n for n in group.nodes if n.returncode not in (0, None) and id(n) not in run.expected_exits]
    if failed:
        culprit = failed[0]
        raise NodeFailedError(culprit.name, f"exited with status {culprit.returncode} at shutdown", culprit.log_tail())
    missing: dict[str, TopicLoss] = {}
    if bag is not None and published:
        # Told from the closed bag (a killed recorder's too): the recorder wrote what it had taken when it stopped.
        rate_hz = float(config.sim_params.get("rate_hz", LandingConfig().rate_hz))
        missing = bag_losses(bag, published, int(final.step), rate_hz)
        for loss in missing.values():
            print(f"orchestrator: the bag misses messages the simulator published: {loss}", file=sys.stderr)
    elif bag is not None:
        print("orchestrator: no final /sim_status: whether the bag holds the whole roll is not known", file=sys.stderr)
    return GraphRunResult(
        bag=bag,
        final_status=final,
        wall_time=end_wall - (first_step_wall or start),
        sim_time=final.elapsed if final else 0.0,
        exit_codes=codes,
        missing=missing,
        first_step_at=first_step_wall,
    )
