"""The fault scenarios of the suite: each runs one short graph with its faults and returns its figures.

:data:`SCENARIOS` maps a name to a function ``(out_dir) -> ScenarioResult``; ``tests/ros/test_faults.py``
asserts on the figures and ``scripts/run_faults.py`` prints them (docs/faults.md). The injector is
:mod:`ebrake_bringup.fault_injector`, the node actions :mod:`ebrake_bringup.node_actions`, the bag
analysis :mod:`ebrake_bringup.run_data`.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ebrake_bringup.fault_injector import (
    MODE_FALLBACK,
    MODE_REGULATING,
    MODE_RELEASED,
    NO_COMMAND,
    SENSOR_TOPICS,
    FaultSpec,
    value_fault,
    with_faults,
)
from ebrake_bringup.node_actions import Action, Actions
from ebrake_bringup.run_data import RunData, bound_violation, log_lines, reference_commands

# --------------------------------------------------------------------------------------------
# Scenarios


@dataclass
class ScenarioResult:
    """What one fault scenario measured.

    Attributes
    ----------
    name : str
        Scenario name (key of :data:`SCENARIOS`).
    figures : dict
        Measured figures, JSON-able (what docs/faults.md reports).
    data : RunData or None
        The run's bag, read back (None when the run had to fail).
    run : object
        The GraphRunResult (None when the run had to fail).
    extra : dict
        Scenario-specific objects (hooks, actions, the error) for the tests.
    wall_time : float
        Wall seconds the scenario took, s.
    """

    name: str
    figures: dict
    data: RunData | None = None
    run: object = None
    extra: dict = field(default_factory=dict)
    wall_time: float = 0.0


SCENARIO = "Dry"
SEED = 0


BOUNDED_LOCKSTEP_SIM = {"lockstep_timeout": 0.5}
BOUNDED_LOCKSTEP_CONTROLLER = {"input_wait": 0.25}
"""Bounded-wait lockstep of the fault scenarios, wall s. Strict lockstep (the default) waits for every input and
fails the run as stalled when one does not come, so a dropped or late message, a killed estimator or a paused
controller can only stop it; the scenarios that test how the graph rides through lost inputs opt in to bounded waits
(the controller answers without what did not come in ``input_wait``, the simulator holds the last valid command
after ``lockstep_timeout``), as the nodes did by default before. Such a run depends on the machine's load."""


def _config(out_dir: Path, bounded: bool = True, **kwargs):
    """The scenarios' graph run; ``bounded`` adds the bounded-wait lockstep parameters (the scenario's own win)."""
    from ebrake_bringup.graph_run import GraphRunConfig

    if bounded:
        kwargs["sim_params"] = {**BOUNDED_LOCKSTEP_SIM, **kwargs.get("sim_params", {})}
        kwargs["controller_params"] = {**BOUNDED_LOCKSTEP_CONTROLLER, **kwargs.get("controller_params", {})}
    return GraphRunConfig(scenario=SCENARIO, out_dir=Path(out_dir), policy="mlp", seed=SEED, **kwargs)


def _ms(steps: int | None, dt: float) -> float | None:
    return None if steps is None else round(steps * dt * 1e3, 3)


BOTH_LOSS = (800, 900)
"""Steps of the loss of both measurement topics: on /sim_status steps (every 100), so its missed steps are counted."""


def _measurement_faults() -> list[FaultSpec]:
    s, w = "/ground_speed", "/wheel_states"
    faults = [
        FaultSpec(w, "duplicate", 200, 210, label="wheel duplicate"),
        FaultSpec(s, "duplicate", 200, 210, label="speed duplicate"),
        FaultSpec(w, "replay", 220, 230, lag=3, label="wheel out of order"),
        FaultSpec(s, "reorder", 240, 250, label="speed reordered"),
        FaultSpec(w, "late", 260, 266, lag=1, label="wheel late"),
        FaultSpec(w, "drop", 300, 400, label="wheel loss"),
        FaultSpec(s, "drop", 500, 600, label="speed loss"),
        # Both at once: no measurement announces the steps, only /clock does.
        FaultSpec(w, "drop", *BOTH_LOSS, label="both loss /wheel_states"),
        FaultSpec(s, "drop", *BOTH_LOSS, label="both loss /ground_speed"),
    ]
    values = [
        (w, 700, "angular_rate[0]", "nan"),
        (w, 703, "angular_rate[0]", "inf"),
        (w, 706, "angular_rate[0]", -50.0),
        (w, 709, "angular_rate[0]", 1e300),
        (w, 712, "brake_torque[1]", "nan"),
        (w, 715, "brake_torque[1]", -1e4),
        (w, 718, "brake_torque[1]", 1e300),
        (s, 721, "speed", "nan"),
        (s, 724, "speed", "-inf"),
        (s, 727, "speed", -10.0),
        (s, 730, "speed", 1e300),
    ]
    faults += [value_fault(topic, k, name, v) for topic, k, name, v in values]
    faults += [
        FaultSpec(w, "stamp", 740, 741, value=1.0, label="wheel stamp +1 s (future)"),
        FaultSpec(w, "stamp", 743, 744, value=-0.5, label="wheel stamp -0.5 s (stale)"),
        FaultSpec(w, "stamp_back", 746, 747, lag=5, label="wheel stamp jumps back 5 ms"),
        FaultSpec(s, "stamp", 749, 750, value=1e6, label="speed stamp +1e6 s (future)"),
        FaultSpec(s, "step", 752, 753, value=10**9, label="speed step +1e9 (absurd)"),
    ]
    return faults


MEASUREMENT_MAX_TIME = 1.3
"""Leaves 400 ms after BOTH_LOSS: the wheels the pilot's demand locked spin up, the estimator refills its window."""


MEASUREMENT_INPUT_WAIT, MEASUREMENT_LOCKSTEP_TIMEOUT = 1.0, 2.0
"""Controller input_wait and simulator lockstep_timeout of this scenario, wall s (BOUNDED_LOCKSTEP: 0.25 and 0.5). Its
benign window is compared with the fault-free in-process loop to the last bit, which holds only while the
controller waits for every estimate, and an estimator tick on a loaded machine can outlast 0.25 s (docs/faults.md,
"How the nodes degrade"). Each loss fault then costs one wait of 1 s wall instead of 0.25 s; no wall time is
asserted."""


def scenario_measurements(out_dir: Path) -> ScenarioResult:
    """Faults 2-4 on the sensor topics: loss, late, duplicate, out of order; bad values; bad stamps."""
    from ebrake_bringup.orchestrator import run_graph

    started = time.monotonic()
    config, hook = with_faults(
        _config(
            out_dir,
            sim_params={"max_time": MEASUREMENT_MAX_TIME, "lockstep_timeout": MEASUREMENT_LOCKSTEP_TIMEOUT},
            controller_params={"input_wait": MEASUREMENT_INPUT_WAIT},
        ),
        _measurement_faults(),
    )
    run = run_graph(config)
    data = RunData.from_bag(run.bag)
    dt = data.dt
    mt = 0.02  # measurement_timeout of controller.yaml (hold before release)
    figures: dict = {"bounds": bound_violation(data), "injected": hook.applied}
    reference = reference_commands(SCENARIO, SEED, MEASUREMENT_MAX_TIME)
    benign = slice(0, 240)  # duplicates and out-of-order replays only
    figures["benign_worst_torque_error_Nm"] = float(np.nanmax(np.abs(data.torque[benign] - reference[benign])))
    for label, start, end in (("wheel loss", 300, 400), ("speed loss", 500, 600), ("both loss", *BOTH_LOSS)):
        released = data.first(start, lambda k: data.both(k, MODE_RELEASED), end)
        recovered = data.first(end, lambda k: data.mode[k, 0] != MODE_RELEASED and data.mode[k, 1] != MODE_RELEASED)
        at_pilot = [
            float(np.max(np.abs(data.torque[k] - data.pilot[k])))
            for k in range(released or end, end)
            if data.both(k, MODE_RELEASED)
        ]
        figures[label] = {
            "time_to_release_ms": _ms(None if released is None else released - start, dt),
            "release_bound_ms": round((mt + dt) * 1e3, 3),
            "worst_gap_to_pilot_demand_Nm": max(at_pilot) if at_pilot else None,
            "recovery_ms_after_data_returns": _ms(None if recovered is None else recovered - end, dt),
            "status_at_release": data.status[released] if released is not None else "",
        }
    figures["both loss"].update(_both_loss_figures(data, out_dir, hook.applied))
    held = {}
    for label, start, end in (("speed reordered", 240, 250), ("wheel late", 260, 266)):
        held[label] = {
            "released_steps": int(sum(data.mode[k, i] == MODE_RELEASED for k in range(start, end + 5) for i in (0, 1))),
            "holding_steps": int(sum("holding last command" in data.status[k] for k in range(start, end + 5))),
        }
    figures["held"] = held
    value_steps = [f.start for f in _measurement_faults() if f.kind in ("value", "stamp", "stamp_back", "step")]
    figures["value_faults"] = {
        "steps": len(value_steps),
        "released_steps": int(sum(data.mode[k, i] == MODE_RELEASED for k in value_steps for i in (0, 1))),
        "holding_steps": int(sum("holding last command" in data.status[k] for k in value_steps)),
        "noted_in_status": int(sum("input rejected at step" in data.status[k] for k in value_steps)),
    }
    keys = (
        "/wheel_states step",
        "/ground_speed step",
        "/wheel_states angular_rate[0]",
        "/wheel_states brake_torque[1]",
        "/ground_speed speed",
        "/wheel_states header.stamp",
        "/ground_speed header.stamp",
    )
    keys += tuple(f"{t} step ({why})" for t in SENSOR_TOPICS for why in ("duplicate", "out of order", "late"))
    figures["rejected"] = {
        node: {key: data.counter(node, f"rejected {key}") for key in keys} for node in ("controller", "estimator")
    }
    figures["timeouts"] = {
        topic: data.counter("controller", f"timeouts {topic}") for topic in ("/wheel_states", "/ground_speed")
    }
    figures["missed_steps"] = int(run.final_status.missed_steps)
    return ScenarioResult("measurements", figures, data, run, {"hook": hook}, time.monotonic() - started)


def _both_loss_figures(data: RunData, out_dir: Path, applied: dict[str, int]) -> dict:
    """What the simulator and the controller did while neither measurement topic came (``BOTH_LOSS``)."""
    start, end = BOTH_LOSS
    dt = data.dt
    missed = {int(s.step): int(s.missed_steps) for s in data.sim_status}
    regulating = data.first(end, lambda k: data.both(k, MODE_REGULATING))
    back = data.first(end, lambda k: data.mode[k, 0] != MODE_RELEASED and data.mode[k, 1] != MODE_RELEASED)
    outage = range(start, end)
    return {
        "dropped_steps": min(applied.get("both loss /wheel_states", 0), applied.get("both loss /ground_speed", 0)),
        # Status k is sent before step k is waited for: the difference counts the misses of steps start..end-1.
        "missed_steps_in_outage": missed[end] - missed[start] if start in missed and end in missed else None,
        "unanswered_steps_in_outage": int(sum(data.mode[k, 0] == NO_COMMAND for k in outage)),
        "answered_without_measurements": data.counter("controller", "answered without measurements"),
        "regulating_ms_after_data_returns": _ms(None if regulating is None else regulating - end, dt),
        # Steps released again once regulation was back (late returning data must be held, not released).
        "released_after_recovery": None
        if back is None
        else int(sum(MODE_RELEASED in data.mode[k] for k in range(back, len(data.steps)))),
        "first_lost_step_wall_ms": round((data.received[start] - data.received[start - 1]) * 1e3, 1),
        "outage_wall_s": round(data.received[end] - data.received[start], 3),
        "log_lines": len(log_lines(out_dir, "controller", "answered without measurements")),
    }


ESTIMATE_FAULTS = [
    # (tick, field or kind, value, expect fallback)
    (200, "optimal_slip", "nan", True),
    (230, "optimal_slip", "inf", True),
    (260, "optimal_slip", -0.1, True),
    (290, "optimal_slip", 1e300, True),
    (320, "sigma", "nan", True),
    (350, "normalized_sigma", -1.0, True),
    (380, "status", 99, True),
]


def _estimate_faults() -> tuple[list[FaultSpec], dict[int, str]]:
    e, c = "/friction_estimate", "/brake_command"
    faults = [value_fault(e, k, name, v, wheel=0) for k, name, v, _ in ESTIMATE_FAULTS]
    faults += [
        FaultSpec(e, "stamp", 410, 411, value=1.0, wheel=0, label="estimate stamp +1 s (future)"),
        FaultSpec(e, "stamp", 440, 441, value=-0.2, wheel=0, label="estimate stamp -0.2 s (stale)"),
        FaultSpec(e, "stamp_back", 470, 471, lag=30, wheel=0, label="estimate stamp jumps back 30 ms"),
        FaultSpec(e, "duplicate", 530, 531, label="estimate duplicate"),
        FaultSpec(e, "replay", 560, 561, lag=20, wheel=0, label="estimate out of order"),
        FaultSpec(e, "value", 590, 591, field="wheel", value=7, wheel=0, label="estimate wheel 7"),
        FaultSpec(e, "step", 620, 621, value=10**6, wheel=0, label="estimate step +1e6"),
    ]
    commands = {650: ("torque[0]", "nan"), 655: ("torque[0]", "inf"), 660: ("torque[1]", -5.0)}
    commands |= {665: ("torque[1]", 1e300), 670: ("torque[0]", 9000.0)}
    faults += [value_fault(c, k, name, v) for k, (name, v) in commands.items()]
    return faults, {k: name for k, (name, _) in commands.items()}


FALLBACK_TICKS = {k: name for k, name, _, _ in ESTIMATE_FAULTS} | {410: "header.stamp", 440: "header.stamp"}
FALLBACK_TICKS[470] = "header.stamp"
NO_FALLBACK_TICKS = {530: "duplicate", 560: "out of order", 590: "wheel", 620: "step"}
BAD_PARAMETERS = {
    "controller": [
        ("max_estimate_age", -1.0),
        ("pilot.torque", "lots"),
        ("fallback_setpoint", math.nan),
        ("policy", "yolo"),
        ("decimation", 5),
        ("sliding_mode.reaching_gain", math.inf),
        ("limits.max_speed", 1e9),
    ],
    "estimator": [("samples", 0), ("kind", 3), ("samples", 100), ("stale_time", math.nan)],
    "sim": [("rate_hz", 1e9), ("seed", "x"), ("scenario", "Wet"), ("max_time", -1.0)],
}
GOOD_PARAMETER = ("controller", "confidence_sigmas", 1.0)
ESTIMATE_MAX_TIME = 1.2
"""Sim seconds of the estimate-fault roll: the faults end at step 620; the rest leaves the parameter services
time to be discovered and to answer (and the nodes to publish the rejections) before the roll ends."""


def scenario_estimates(out_dir: Path) -> ScenarioResult:
    """Faults 3-5 on estimates and commands, and bad runtime parameters on all three nodes."""
    from ebrake_bringup.orchestrator import run_graph

    started = time.monotonic()
    faults, command_faults = _estimate_faults()
    actions = [Action(0.1, "set_parameters", node, parameters=list(params)) for node, params in BAD_PARAMETERS.items()]
    actions.append(Action(0.1, "set_parameters", GOOD_PARAMETER[0], parameters=[GOOD_PARAMETER[1:]]))
    base = _config(out_dir, sim_params={"max_time": ESTIMATE_MAX_TIME}, hooks=(Actions(actions),))
    config, hook = with_faults(base, faults)
    run = run_graph(config)
    data = RunData.from_bag(run.bag)
    dt = data.dt
    figures: dict = {"bounds": bound_violation(data, skip=set(command_faults)), "injected": hook.applied}
    fallbacks = {}
    for tick, name in FALLBACK_TICKS.items():
        fell = data.first(tick, lambda k: data.mode[k, 0] == MODE_FALLBACK, tick + 10)
        back = data.first(tick + 1, lambda k: data.mode[k, 0] == MODE_REGULATING, tick + 30)
        fallbacks[f"{name}@{tick}"] = {
            "regulating_before": bool(data.mode[tick - 1, 0] == MODE_REGULATING),
            "time_to_fallback_ms": _ms(None if fell is None else fell - tick, dt),
            "right_wheel_mode": int(data.mode[tick, 1]),
            "status": data.status[fell] if fell is not None else "",
            "recovered_after_ms": _ms(None if back is None else back - tick, dt),
        }
    figures["fallback"] = fallbacks
    figures["no_fallback"] = {
        f"{what}@{tick}": int(sum(data.mode[k, 0] == MODE_FALLBACK for k in range(tick, tick + 10)))
        for tick, what in NO_FALLBACK_TICKS.items()
    }
    keys = ("optimal_slip", "sigma", "normalized_sigma", "status", "header.stamp", "step", "wheel")
    figures["rejected_estimates"] = {
        key: data.counter("controller", f"rejected /friction_estimate {key}") for key in keys
    }
    figures["commands"] = {
        "rejected_by_sim": int(run.final_status.rejected_commands),
        "injected": len(command_faults),
        "log_lines": {
            f"{name}@{k}": bool([line for line in log_lines(out_dir, "sim", f"/brake_command {name} =")])
            for k, name in command_faults.items()
        },
    }
    params = {}
    for action in actions:
        results = action.result.get("results", [])
        params[action.node if action.parameters != [GOOD_PARAMETER[1:]] else "good"] = results
    figures["parameters"] = params
    figures["parameter_counters"] = {
        node: sum(data.counter(node, f"rejected parameter {name}") for name in {n for n, _ in plist})
        for node, plist in BAD_PARAMETERS.items()
    }
    figures["missed_steps"] = int(run.final_status.missed_steps)
    return ScenarioResult(
        "estimates", figures, data, run, {"hook": hook, "actions": actions}, time.monotonic() - started
    )


RESTART_MAX_TIME = 10.0
"""Sim-time bound of the restart roll, s: long enough that the restarted process (seconds of wall time to import
torch and load the model, more on a loaded machine, while the roll goes on in fallback) is up before the roll
ends (a Dry roll in fallback stops by itself after about 6 s)."""
KILL_AT, RESTART_AT = 0.3, 0.4


def scenario_estimator_restart(out_dir: Path) -> ScenarioResult:
    """Fault 1: the estimator is SIGKILLed mid-roll and started again; the roll goes on in fallback."""
    from ebrake_bringup.orchestrator import run_graph

    started = time.monotonic()
    actions = [Action(KILL_AT, "kill", "estimator"), Action(RESTART_AT, "restart", "estimator")]
    config = _config(out_dir, sim_params={"max_time": RESTART_MAX_TIME}, hooks=(Actions(actions),))
    run = run_graph(config)
    data = RunData.from_bag(run.bag)
    dt = data.dt
    ticks = sorted(set(data.ticks(0)))
    gaps = [(a, b) for a, b in zip(ticks, ticks[1:], strict=False) if b - a > 10]
    figures: dict = {"bounds": bound_violation(data), "missed_steps": int(run.final_status.missed_steps)}
    for key in ("last_tick_before_kill", "first_tick_after_restart", "time_to_fallback_ms", "outage_not_fallback"):
        figures[key] = None  # stays None if the run shows no outage (the test then says so)
    figures["recovery_ms_after_first_new_estimate"] = None
    if gaps:
        last, first_new = gaps[0]
        missing = last + 10
        fell = data.first(last + 1, lambda k: data.both(k, MODE_FALLBACK))
        back = data.first(first_new, lambda k: data.both(k, MODE_REGULATING))
        outage = range(fell or missing, first_new)
        figures.update(
            last_tick_before_kill=last,
            first_tick_after_restart=first_new,
            time_to_fallback_ms=_ms(None if fell is None else fell - missing, dt),
            fallback_after_last_estimate_ms=_ms(None if fell is None else fell - last, dt),
            status_at_fallback=data.status[fell] if fell is not None else "",
            outage_steps=len(outage),
            outage_not_fallback=int(sum(not data.both(k, MODE_FALLBACK) for k in outage)),
            outage_sim_s=round(len(outage) * dt, 3),
            recovery_ms_after_first_new_estimate=_ms(None if back is None else back - first_new, dt),
            end_reason=str(run.final_status.reason),
        )
    # How often the controller waited a tick out in full: once when the estimator died, then it stopped waiting.
    figures["estimate_timeouts"] = data.counter("controller", "timeouts /friction_estimate")
    figures["kill_sim_time"] = actions[0].result.get("sim_time")
    figures["restart_sim_time"] = actions[1].result.get("sim_time")
    figures["exit_codes"] = dict(run.exit_codes)
    figures["killed_exit_code"] = actions[0].process.returncode if actions[0].process else None
    figures["restarted_exit_code"] = actions[1].process.returncode if actions[1].process else None
    del figures["exit_codes"]["estimator"]  # both processes are labelled estimator: given apart above
    return ScenarioResult("estimator_restart", figures, data, run, {"actions": actions}, time.monotonic() - started)


PAUSE_AT, PAUSE_S, RECORDER_KILL_AT = 0.3, 1.0, 0.6
PAUSE_LOCKSTEP_TIMEOUT = 0.05
"""Short, so that the pause misses about PAUSE_S / PAUSE_LOCKSTEP_TIMEOUT = 20 steps in little wall time."""
PAUSE_MAX_TIME = 0.9


def scenario_delay_and_recorder(out_dir: Path) -> ScenarioResult:
    """Faults 6 and 7: the controller is stopped (slow callbacks) so steps are missed; the recorder is SIGKILLed."""
    from ebrake_bringup.bag import read_bag
    from ebrake_bringup.orchestrator import run_graph

    started = time.monotonic()
    actions = [
        Action(PAUSE_AT, "pause", "controller", duration=PAUSE_S),
        Action(RECORDER_KILL_AT, "kill", "recorder"),
    ]
    sim_params = {"max_time": PAUSE_MAX_TIME, "lockstep_timeout": PAUSE_LOCKSTEP_TIMEOUT}
    run = run_graph(_config(out_dir, sim_params=sim_params, hooks=(Actions(actions),)))
    bag = read_bag(run.bag)  # a killed recorder's bag must open as it is
    data = RunData.from_bag(run.bag)
    acknowledged = actions[1].result.get("acknowledged", {})
    counts = bag.counts
    truth_steps = bag["/ground_truth"]["step"] if "/ground_truth" in bag.topics else np.array([])
    statuses = {int(s.step): int(s.missed_steps) for s in data.sim_status}
    before = max((m for k, m in statuses.items() if k <= int(PAUSE_AT * 1000)), default=0)
    figures = {
        "bounds": bound_violation(data),
        "missed_steps": int(run.final_status.missed_steps),
        "missed_before_pause": before,
        "paused_wall_s": PAUSE_S,
        "lockstep_timeout_s": PAUSE_LOCKSTEP_TIMEOUT,
        "pause_sim_time": actions[0].result.get("sim_time"),
        "recorder_kill_sim_time": actions[1].result.get("sim_time"),
        "acknowledged_at_kill": acknowledged,
        "in_bag": counts,
        "lost_acknowledged": {t: max(0, n - counts.get(t, 0)) for t, n in acknowledged.items()},
        "ground_truth_contiguous": bool(len(truth_steps) and np.array_equal(truth_steps, np.arange(len(truth_steps)))),
        "end_reason": str(run.final_status.reason),
        "exit_codes": dict(run.exit_codes),
    }
    return ScenarioResult("delay_and_recorder", figures, data, run, {"actions": actions}, time.monotonic() - started)


def scenario_node_failure(out_dir: Path, node: str = "controller") -> ScenarioResult:
    """The orchestrator names a node that dies mid-roll (not a planned fault) and leaves no process behind."""
    import subprocess

    from ebrake_bringup.graph_run import NodeFailedError
    from ebrake_bringup.orchestrator import run_graph

    started = time.monotonic()

    def children() -> set[int]:
        out = subprocess.run(["pgrep", "-P", str(os.getpid())], capture_output=True, text=True).stdout
        return {int(p) for p in out.split()}

    before = children()
    actions = [Action(0.2, "kill", node, tolerate=False)]
    error: NodeFailedError | None = None
    try:
        run_graph(_config(out_dir, bounded=False, sim_params={"max_time": 2.0}, hooks=(Actions(actions),)))
    except NodeFailedError as exc:
        error = exc
    killed_wall = actions[0].result.get("wall")
    figures = {
        "failed_node": error.node if error else None,
        "message": str(error).splitlines()[0] if error else "",
        "left_behind": sorted(children() - before),
        "wall_s_from_kill_to_return": round(time.monotonic() - killed_wall, 2) if killed_wall else None,
    }
    return ScenarioResult("node_failure", figures, None, None, {"error": error}, time.monotonic() - started)


SCENARIOS: dict[str, Callable[[Path], ScenarioResult]] = {
    "estimator_restart": scenario_estimator_restart,
    "measurements": scenario_measurements,
    "estimates": scenario_estimates,
    "delay_and_recorder": scenario_delay_and_recorder,
    "node_failure": scenario_node_failure,
}
