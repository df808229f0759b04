"""Fault injection into the real graph (separate processes over DDS): the brake graph degrades safely.

Each scenario of ``ebrake_bringup.faults`` runs one short landing (Dry, mlp, seed 0) with its faults
and is shared by the tests that check one requirement each against its measured figures:

- the torque command is never NaN, never negative, never above min(pilot demand, actuator max);
- a stale or invalid estimate puts the wheel on the fallback set point within 50 ms of sim time,
  with the reason in the status, and the controller recovers by itself;
- loss of wheel-rate or speed data releases anti-skid to the pilot's demand, and says so, also when
  both measurement topics are lost (the controller then knows the steps from /clock alone);
- every bad value is rejected with a log line naming topic, field and value, and a counter;
- the orchestrator names a node that failed and leaves no process behind.

Figures (times, counts, torque errors) are what ``scripts/run_faults.py`` prints into
docs/faults.md; wall-clock timings are never asserted.

The scenarios that lose, delay or stop inputs run the bounded-wait lockstep
(``ebrake_bringup.faults.BOUNDED_LOCKSTEP_*``): the default, strict lockstep waits for every input and can
only fail as stalled when one is lost, which ``tests/ros/test_lockstep_determinism.py`` checks.
"""

from __future__ import annotations

import pytest

from ebrake_bringup import faults
from ebrake_bringup.fault_injector import MODE_REGULATING
from ebrake_bringup.faults import BAD_PARAMETERS, BOTH_LOSS, FALLBACK_TICKS, ScenarioResult
from ebrake_bringup.run_data import log_lines

MEASUREMENT_TIMEOUT_MS = 20.0  # controller.yaml measurement_timeout
FALLBACK_LIMIT_MS = 50.0  # issue 6: fallback within 50 ms of sim time
MAX_MISSED_AT_KILL = 3


def _run(tmp_path_factory, name: str) -> ScenarioResult:
    out = tmp_path_factory.mktemp(name)
    return faults.SCENARIOS[name](out)


@pytest.fixture(scope="module")
def restart(tmp_path_factory) -> ScenarioResult:
    result = _run(tmp_path_factory, "estimator_restart")
    kill_step = round(faults.KILL_AT / result.data.dt)
    before = [k for k in result.data.ticks(0) if k < kill_step]
    if not before or max(before) < kill_step - 20:
        # The bag lacks ticks the estimator sent well before it was killed, or all of them (a CI run: the killed
        # estimator's writer never matched the recorder's reader, the first tick in the bag was the restarted
        # one's 580): a recorder start-up loss, issue 11 items 19-20, not yet fixed. The run cannot show the
        # fault: one more run, and the figures say so.
        result = _run(tmp_path_factory, "estimator_restart")
        result.figures["rerun_after_incomplete_bag"] = max(before, default=None)
    return result


@pytest.fixture(scope="module")
def measurements(tmp_path_factory) -> ScenarioResult:
    return _run(tmp_path_factory, "measurements")


@pytest.fixture(scope="module")
def estimates(tmp_path_factory) -> ScenarioResult:
    return _run(tmp_path_factory, "estimates")


@pytest.fixture(scope="module")
def delay(tmp_path_factory) -> ScenarioResult:
    result = _run(tmp_path_factory, "delay_and_recorder")
    if result.figures["bounds"]["answered"] == 0:
        # The bag holds no /brake_command: the recorder's reader matched the controller's writer only after the
        # recorder was killed (a CI run: 580 steps of the simulator's topics, 0 commands). The commands sent
        # before that match are lost to the bag (open, issue 11 items 19-20), so the run cannot show the bounds:
        # one more run, and the figures say so.
        result = _run(tmp_path_factory, "delay_and_recorder")
        result.figures["rerun_after_no_recorded_command"] = True
    return result


def _assert_bounded(figures: dict) -> None:
    bounds = figures["bounds"]
    assert bounds["answered"] > 0
    assert bounds["nan_commands"] == 0, bounds
    assert bounds["below_zero"] == 0.0, bounds
    assert bounds["above_cap"] == 0.0, bounds  # never above min(pilot demand, actuator max_torque)
    assert bounds["applied_above_max"] == 0.0, bounds


# -- 1. the estimator process is killed mid-roll, then restarted ------------------------------------------


def test_killed_estimator_falls_back_within_50_ms_and_the_roll_goes_on(restart):
    f = restart.figures
    assert f["time_to_fallback_ms"] is not None and f["time_to_fallback_ms"] <= FALLBACK_LIMIT_MS, f
    assert "fallback" in f["status_at_fallback"] and "stale" in f["status_at_fallback"], f
    assert f["outage_not_fallback"] == 0, f"a step of the outage left the fallback set point: {f}"
    # The controller waited one estimator tick out in full when the estimator died, then stopped waiting: the
    # roll went on at speed. The restart is a second event: the new process's first tick may be waited out once
    # more while it loads its model, so two full waits at most over the run (not one per tick of the outage).
    assert 1 <= f["estimate_timeouts"] <= 2, f
    # The simulator may miss a step or so while DDS still delivers to the killed reader (a publish stalled
    # about 1.7 s once, here); the held command is the last valid one, bounded like every other.
    assert f["missed_steps"] <= MAX_MISSED_AT_KILL, f
    assert f["killed_exit_code"] == -9, f
    assert all(code == 0 for code in f["exit_codes"].values()), f
    _assert_bounded(f)


def test_restarted_estimator_brings_regulation_back_by_itself(restart):
    f = restart.figures
    assert f["first_tick_after_restart"] is not None, f"no estimate after the restart: {f}"
    assert f["recovery_ms_after_first_new_estimate"] is not None, f"never regulating again after the restart: {f}"
    assert f["restarted_exit_code"] == 0, f


# -- 2-4. sensor topics: loss, late, duplicate, out of order, bad values, bad stamps --------------------


@pytest.mark.parametrize("loss", ["wheel loss", "speed loss"])
def test_sensor_loss_releases_to_pilot_demand_and_recovers(measurements, loss):
    f = measurements.figures[loss]
    assert f["time_to_release_ms"] is not None and f["time_to_release_ms"] <= f["release_bound_ms"], f
    assert f["worst_gap_to_pilot_demand_Nm"] == 0.0, "released torque is not the pilot's demand"
    assert "released to pilot demand" in f["status_at_release"]
    assert f["recovery_ms_after_data_returns"] is not None and f["recovery_ms_after_data_returns"] <= 1.0, f


def test_both_measurement_topics_lost_release_from_the_clock_without_missed_steps(measurements):
    f = measurements.figures["both loss"]
    # No measurement announces the steps: the controller answers each one from /clock, in lockstep.
    assert f["dropped_steps"] == BOTH_LOSS[1] - BOTH_LOSS[0], f
    assert f["missed_steps_in_outage"] == 0, f
    assert f["unanswered_steps_in_outage"] == 0, f
    assert f["answered_without_measurements"] >= f["dropped_steps"], f
    # Hold for at most measurement_timeout, then both wheels exactly at the pilot's demand, said in status and log.
    assert f["time_to_release_ms"] is not None and f["time_to_release_ms"] <= f["release_bound_ms"], f
    assert f["worst_gap_to_pilot_demand_Nm"] == 0.0, "released torque is not the pilot's demand"
    assert "released to pilot demand" in f["status_at_release"]
    for topic in ("/ground_speed", "/wheel_states"):
        assert topic in f["status_at_release"], f["status_at_release"]
    assert f["log_lines"] >= 1
    # Regulation resumes by itself. The measurements come through the injector, the tick straight from the
    # simulator: a returning step whose data comes more than lost_input_wait (2 ms wall) after its tick is answered
    # without it, so on a loaded machine recovery can take a step or two more than after a single-topic loss;
    # bounded here by the hold limit. Late returning data is held, never released again.
    assert f["recovery_ms_after_data_returns"] is not None, f
    assert f["recovery_ms_after_data_returns"] <= MEASUREMENT_TIMEOUT_MS, f
    assert f["released_after_recovery"] == 0, f
    assert f["regulating_ms_after_data_returns"] is not None, f
    assert measurements.figures["missed_steps"] == 0
    _assert_bounded(measurements.figures)


def test_late_reordered_and_duplicate_messages_are_rejected_without_release(measurements):
    f = measurements.figures
    injected = f["injected"]
    controller = f["rejected"]["controller"]
    # Every duplicate, replayed, late or swapped message is rejected, by step, with a counter. Late
    # arrivals can also be the machine's doing while an input is not waited for: at least the injected.
    assert controller["/wheel_states step (duplicate)"] == injected["wheel duplicate"], controller
    assert controller["/ground_speed step (duplicate)"] == injected["speed duplicate"], controller
    wheel = injected["wheel duplicate"] + injected["wheel out of order"] + injected["wheel late"]
    speed = injected["speed duplicate"] + injected["speed reordered"]
    assert controller["/wheel_states step"] >= wheel, controller
    assert controller["/ground_speed step"] >= speed, controller
    # Duplicates and old replays change nothing: the graph still computes the fault-free loop.
    assert f["benign_worst_torque_error_Nm"] < 1e-6
    # Late data is missing data: the wheel holds its command (shorter than the 20 ms timeout), no release.
    for held in f["held"].values():
        assert held["released_steps"] == 0 and held["holding_steps"] > 0, held
    _assert_bounded(f)


def test_bad_sensor_values_and_stamps_are_rejected_logged_and_counted(measurements):
    f = measurements.figures
    rejected = f["rejected"]
    expected = {
        "/wheel_states angular_rate[0]": 4,  # nan, inf, -50, 1e300
        "/wheel_states brake_torque[1]": 3,  # nan, -1e4, 1e300
        "/ground_speed speed": 4,  # nan, -inf, -10, 1e300
        "/wheel_states header.stamp": 3,  # +1 s, -0.5 s, jumps back 5 ms
        "/ground_speed header.stamp": 2,  # +1e6 s, a step 1e9 ahead of its stamp
    }
    for node in ("controller", "estimator"):
        for key, n in expected.items():
            assert rejected[node][key] == n, (node, key, rejected[node])
    # One step of bad data holds that wheel's command and is noted in the status; nothing is released.
    values = f["value_faults"]
    assert values["released_steps"] == 0
    assert values["holding_steps"] == values["steps"] == values["noted_in_status"]
    out = measurements.run.bag.parent
    logged = [
        "/wheel_states angular_rate[0] = nan",
        "/wheel_states angular_rate[0] = inf",
        "/wheel_states angular_rate[0] = -50.0",
        "/wheel_states angular_rate[0] = 1e+300",
        "/wheel_states brake_torque[1] = -10000.0",
        "/ground_speed speed = nan",
        "/ground_speed speed = -inf",
    ]
    for node in ("controller", "estimator"):
        for text in logged:
            assert log_lines(out, node, f"rejected {text}"), (node, text)
    assert log_lines(out, "controller", "rejected /wheel_states header.stamp")


# -- 3-5. estimates, commands, parameters ----------------------------------------------------------------


def test_invalid_or_badly_stamped_estimate_falls_back_at_once_and_recovers(estimates):
    f = estimates.figures
    assert set(f["fallback"]) == {f"{name}@{tick}" for tick, name in FALLBACK_TICKS.items()}
    for label, entry in f["fallback"].items():
        assert entry["regulating_before"], label
        assert entry["time_to_fallback_ms"] is not None and entry["time_to_fallback_ms"] <= FALLBACK_LIMIT_MS, label
        field = label.split("@")[0]
        assert "fallback" in entry["status"] and field in entry["status"], (label, entry["status"])
        assert entry["right_wheel_mode"] == MODE_REGULATING, label  # the other wheel is not affected
        assert entry["recovered_after_ms"] is not None, f"{label}: not regulating again"
    # Out-of-sequence or unattributable estimates are dropped; the previous (young) estimate stays in use.
    assert all(n == 0 for n in f["no_fallback"].values()), f["no_fallback"]
    rejected = f["rejected_estimates"]
    assert rejected == {
        "optimal_slip": 4,
        "sigma": 1,
        "normalized_sigma": 1,
        "status": 1,
        "header.stamp": 3,
        "step": 4,  # two duplicates (both wheels), one replay, one step 1e6 ahead
        "wheel": 1,
    }
    _assert_bounded(f)


def test_bad_commands_are_rejected_by_the_simulator(estimates):
    commands = estimates.figures["commands"]
    assert commands["rejected_by_sim"] == commands["injected"] == 5
    assert all(commands["log_lines"].values()), commands["log_lines"]


def test_bad_runtime_parameters_are_rejected_logged_and_counted(estimates):
    f = estimates.figures
    for node, params in BAD_PARAMETERS.items():
        results = f["parameters"][node]
        assert [r["name"] for r in results] == [name for name, _ in params], node
        for r in results:
            assert not r["successful"] and r["reason"], (node, r)
        assert f["parameter_counters"][node] == len(params), node
    assert [r["successful"] for r in f["parameters"]["good"]] == [True]
    assert f["missed_steps"] == 0
    assert all(code == 0 for code in estimates.run.exit_codes.values()), estimates.run.exit_codes


# -- 6. slow controller; 7. killed recorder ----------------------------------------------------------------


def test_delayed_controller_misses_steps_and_the_plant_gets_a_bounded_command(delay):
    f = delay.figures
    assert f["missed_steps"] > f["missed_before_pause"], f"the pause made the simulator miss no step: {f}"
    assert f["end_reason"] == "max_time"
    assert f["exit_codes"]["controller"] == 0
    _assert_bounded(f)


def test_killed_recorder_keeps_every_acknowledged_message(delay):
    f = delay.figures
    assert f["acknowledged_at_kill"], "nothing was acknowledged before the kill"
    assert all(n == 0 for n in f["lost_acknowledged"].values()), f["lost_acknowledged"]
    assert f["ground_truth_contiguous"]
    assert f["exit_codes"]["recorder"] == -9
    assert all(code == 0 for name, code in f["exit_codes"].items() if name != "recorder")


# -- the orchestrator --------------------------------------------------------------------------------------


def test_orchestrator_names_the_node_that_died_and_leaves_no_process(tmp_path):
    result = faults.scenario_node_failure(tmp_path, "controller")
    assert result.figures["failed_node"] == "controller"
    assert "exited with status -9" in result.figures["message"]
    assert result.figures["left_behind"] == []


# -- overload in wall-clock mode ----------------------------------------------------------------------------


class _Sent:
    """Stands in for the /brake_command publisher: keeps (step, torque) of each command."""

    def __init__(self) -> None:
        self.commands: list[tuple[int, tuple[float, float]]] = []

    def publish(self, msg) -> None:
        self.commands.append((msg.step, (float(msg.torque[0]), float(msg.torque[1]))))


ROLL_STEP = 2000
"""First step of the overload tests: 2 s into the roll, past the pilot's ramp, so the law sets the torque."""


def _step_messages(k: int):
    """GroundSpeed and WheelStates of plant step ``ROLL_STEP + k`` at 1 kHz: a braked wheel pair at some slip."""
    from ebrake_msgs.msg import GroundSpeed, WheelStates

    speed, wheels = GroundSpeed(), WheelStates()
    k += ROLL_STEP
    for msg in (speed, wheels):
        msg.step = k
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
    speed.speed = 60.0 - 0.01 * k
    wheels.angular_rate[0], wheels.angular_rate[1] = 0.9 * speed.speed / 0.3, 0.88 * speed.speed / 0.3
    wheels.brake_torque[0], wheels.brake_torque[1] = 2000.0 + k, 2100.0 - k
    return speed, wheels


def _wall_clock_controller():
    from rclpy.parameter import Parameter

    from ebrake_controller.controller_node import ControllerNode

    node = ControllerNode([Parameter("lockstep", value=False), Parameter("policy", value="fixed")])
    node._pub = _Sent()
    return node


def _reference_torques(node, steps: list[int]) -> list[tuple[float, float]]:
    """The core alone answering ``steps`` in turn: what the node must send for them."""
    from ebrake_common.measurement import Measurement
    from ebrake_controller.controller import Controller
    from ebrake_sim.plant import LandingConfig

    core = Controller(node.core.config, node.core.aircraft, node.core.actuator)
    dt = LandingConfig(rate_hz=1000.0).dt  # a step's sim time is the plant's k * dt, as the node takes it
    out = []
    for k in steps:
        speed, wheels = _step_messages(k)
        m = Measurement(speed.step, speed.step * dt, speed.speed, tuple(wheels.angular_rate.tolist()),
                        tuple(wheels.brake_torque.tolist()))  # fmt: skip
        out.append(core.command(m).torque)
    return out


def test_wall_clock_backlog_answers_the_newest_complete_step_and_counts_the_skipped(ros_domain):
    node = _wall_clock_controller()
    try:
        # A backlog as the waiter takes it, topic by topic: speeds 0..4, then wheels 0..3.
        batch = [_step_messages(k) for k in range(5)]
        node._queued.extend(speed for speed, _ in batch)
        node._queued.extend(wheels for _, wheels in batch[:4])
        node._take_queued()
        # Step 3 is the newest with both measurements: answered (speed 4 began the next step), 0..2 skipped.
        assert [k - ROLL_STEP for k, _ in node._pub.commands] == [3]
        assert node.skipped_steps == 3
        assert node.guard.total == 0, node.guard.counts  # nothing rejected as late or duplicate
        assert node._pending is not None and node._pending.step == ROLL_STEP + 4
        node._queued.append(_step_messages(4)[1])
        node._take_queued()
        assert not node._missing(node._pending)
        node._answer()
        assert [k - ROLL_STEP for k, _ in node._pub.commands] == [3, 4]
        sent = [t for _, t in node._pub.commands]
        assert sent == _reference_torques(node, [3, 4])
        assert sent != _reference_torques(node, [0, 1, 2, 3, 4])[3:]  # the skipped steps are not in the core's state
        assert node.skipped_steps == 3
    finally:
        node.destroy_node()


def test_wall_clock_without_backlog_answers_every_step_as_the_core(ros_domain):
    node = _wall_clock_controller()
    try:
        for k in range(6):
            node._queued.extend(_step_messages(k))
            node._take_queued()
            assert not node._missing(node._pending)
            node._answer()
        assert [k - ROLL_STEP for k, _ in node._pub.commands] == list(range(6))
        assert [t for _, t in node._pub.commands] == _reference_torques(node, list(range(6)))
        assert node.skipped_steps == 0 and node.guard.total == 0
    finally:
        node.destroy_node()


def test_wall_clock_batch_completes_the_pending_step_before_the_next_one_starts(ros_domain):
    node = _wall_clock_controller()
    try:
        speed0, wheels0 = _step_messages(0)
        node._queued.append(speed0)
        node._take_queued()
        # Taken topic by topic: the next step's speed comes before this step's wheel states.
        node._queued.extend([_step_messages(1)[0], wheels0])
        node._take_queued()
        assert node._pub.commands == [(ROLL_STEP, _reference_torques(node, [0])[0])]
        assert node.guard.total == 0, node.guard.counts  # wheel states 0 were used, not rejected as late
        assert node._pending.step == ROLL_STEP + 1 and node.skipped_steps == 0
    finally:
        node.destroy_node()
